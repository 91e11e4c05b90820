"""The study's findings as checks on the simulated cell run the study's way.

Each finding names the study's figure (§ of the study; real-cell.md) and how ours is measured;
:func:`evaluate_findings` turns the case outcomes of :mod:`loadcomp.analysis.thesis` into
:class:`Finding` rows; :func:`thesis_check` runs the cases and checks them. The thresholds are the
study's numbers; where the study gives a direction only ("larger", "above"), the check is that
direction.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from loadcomp.analysis.thesis import (
    CaseOutcome,
    SpringRate,
    idealised_accel_dev,
    lab_spring_rates,
    run_thesis_cases,
    step_settling_n,
)
from loadcomp.processing.estimators import PUBLISHED
from loadcomp.processing.peaks import KGF_N
from loadcomp.runtime.config import PipelineConfig
from loadcomp.sim import CellParams, cell_params

FREE_AIR_FAIL_MIN = 20
"""§5.3: all but two of 24 estimator × free-air cases failed ±0.4 kgf (we require ≥ 20)."""
FAR_BELOW = 0.5
"""'far below uncompensated': every compensated |deviation| under this share of the raw one."""
UNCOMP_PCT = (3.0, 8.0)
COMP_PCT = (0.0, 2.5)
U95_PCT = (0.1, 0.15)
ACCEL_EXCESS = (2000.0, 4000.0)
"""§6.1.7: peak accelerations up to ≈ 3000 mm/s² above the generated profile."""
STATIC_DEV_MM = {"TA22": (0.85, 0.05), "TA48": (0.34, 0.05)}
STATIC_READING_KGF = (0.41, 0.05)
STEP_SETTLE_N = (2.0, 4.0)
"""§6.2.4: the reading settled 3 N below its immediate response."""


@dataclass
class Finding:
    """One finding: the study's figure (text), ours, and whether they agree."""

    name: str
    thesis: str
    value: float | str
    ok: bool


@dataclass
class ThesisCheck:
    findings: list[Finding] = field(default_factory=list)
    outcomes: list[CaseOutcome] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return all(f.ok for f in self.findings)

    def to_dict(self) -> dict[str, Any]:
        return {"ok": self.ok, "findings": [asdict(f) for f in self.findings]}


def _row(o: CaseOutcome, est: str) -> dict[str, float | None]:
    return next(r for r in o.rows if r["estimator"] == est)


def _val(o: CaseOutcome, est: str, key: str) -> float:
    v = _row(o, est)[key]
    return float(v) if v is not None else math.nan


def evaluate_findings(outs: Sequence[CaseOutcome], sim: CellParams,
                      rates: dict[str, SpringRate], step: tuple[float, float],
                      tol_kgf: float) -> list[Finding]:
    """Every finding (module docstring); ``step``: (immediate − settled, step size) in N."""
    out: list[Finding] = []
    free = [o for o in outs if o.test_object == "free"]
    springs = [o for o in outs if o.test_object != "free"]
    by = {(o.test_object, o.depth_mm, o.rate_cpm): o for o in outs}

    # --- free air
    devs = {e: [abs(_val(o, e, "mean_dev_kgf")) for o in free] for e in PUBLISHED}
    fails = sum(1 for e in PUBLISHED for v in devs[e] if v > tol_kgf)
    out.append(Finding("free air: estimator × case combinations failing ±0.4 kgf",
                       f"22 of 24 (§5.3); ≥ {FREE_AIR_FAIL_MIN}", f"{fails} of "
                       f"{len(PUBLISHED) * len(free)}", fails >= FREE_AIR_FAIL_MIN))
    mean = {e: float(np.mean(v)) for e, v in devs.items()}
    order = sorted(mean, key=lambda e: mean[e])
    out.append(Finding("free air: lowest mean |deviation|", "ldd (§5.3)",
                       f"{order[0]} ({mean[order[0]]:.2f} kgf)", order[0] == "ldd"))
    out.append(Finding("free air: highest mean |deviation| of the four", "diff (§5.3)",
                       f"{order[-1]} ({mean[order[-1]]:.2f} kgf)", order[-1] == "diff"))
    ratio = max(abs(_val(o, e, "mean_dev_kgf")) / abs(_val(o, "none", "mean_dev_kgf"))
                for o in free for e in PUBLISHED)
    out.append(Finding("free air: compensated / uncompensated |deviation| (worst)",
                       f"far below (§5.3); < {FAR_BELOW}", round(ratio, 3), ratio < FAR_BELOW))

    # --- springs
    unc = [abs(_val(o, "none", "mean_dev_pct")) for o in springs]
    lo, hi = UNCOMP_PCT
    out.append(Finding("springs: uncompensated |deviation| in every case, % of reference",
                       "3–8 % (§6.1.1)", f"{min(unc):.2f} … {max(unc):.2f} %",
                       all(lo <= v <= hi for v in unc)))
    comp = [abs(_val(o, e, "mean_dev_pct")) for o in springs for e in PUBLISHED]
    lo, hi = COMP_PCT
    out.append(Finding("springs: compensated |deviation| in every case and estimator, %",
                       "0–2.5 % (§6.1.1)", f"{min(comp):.2f} … {max(comp):.2f} %",
                       all(lo <= v <= hi for v in comp)))
    best = [min(PUBLISHED, key=lambda e: abs(_val(o, e, "mean_dev_pct"))) for o in springs]
    n_diff = best.count("diff")
    out.append(Finding("springs: cases where diff has the smallest |deviation|",
                       "most (§5.5)", f"{n_diff} of {len(springs)}", n_diff > len(springs) / 2))
    u95 = [_val(o, e, "u95_kgf") * KGF_N / (_ref(o) or math.nan) * 100.0
           for o in springs for e in PUBLISHED]
    lo, hi = U95_PCT
    out.append(Finding("springs: U95 of the mean deviation, % of reference",
                       "0.1–0.15 % (§6.1.1)", f"{min(u95):.3f} … {max(u95):.3f} %",
                       all(lo <= v <= hi for v in u95)))
    rise = _rise(by)
    out.append(Finding("springs: share of the 80→120 cpm rise of the uncompensated error "
                       "that happens 80→100 (mean over spring setups)", "mostly (§6.1.8)",
                       round(rise, 2), rise > 0.5))
    drop = by.get(("TA22", 80.0, 120.0)), by.get(("TA22", 80.0, 100.0))
    d = (abs(_val(drop[0], "none", "mean_dev_pct")) - abs(_val(drop[1], "none", "mean_dev_pct"))
         if drop[0] and drop[1] else math.nan)
    out.append(Finding("TA22 80 mm: uncompensated |deviation| 120 − 100 cpm, %",
                       "a decrease (§5.5)", round(d, 3), d < 0))

    # --- accelerations
    key = by.get(("free", 80.0, 120.0))
    if key is not None:
        ideal = idealised_accel_dev(80.0, 120.0, sim)
        worse = {e: key.accel_dev[e] / ideal[e] for e in PUBLISHED}
        out.append(Finding("80 mm/120 cpm free air: estimate − accelerometer at the peaks, "
                           "cell / idealised simulation (smallest over the estimators)",
                           "larger than in simulation (§5.2)",
                           round(min(worse.values()), 2), min(worse.values()) > 1.0))
    exc = [max(o.accel_excess) for o in outs]
    top = max(outs, key=lambda o: max(o.accel_excess))
    lo, hi = ACCEL_EXCESS
    out.append(Finding("peak acceleration of the tool above the generated profile: largest "
                       "(up or down)", "up to ≈ 3000 mm/s² (§5.2, §6.1.7)",
                       f"{max(exc):.0f} mm/s² ({top.case})", lo <= max(exc) <= hi))
    out.append(Finding("… above it in every case", "above (§5.2)",
                       f"smallest {min(exc):.0f} mm/s²", min(exc) > 0))

    # --- dynamic depth deviation (robot − interferometer at the bottom)
    ok, worst = True, []
    for r in (80.0, 100.0, 120.0):
        f, t48, t22 = (by.get(("free", 50.0, r)), by.get(("TA48", 50.0, r)),
                       by.get(("TA22", 50.0, r)))
        if not (f and t48 and t22):
            continue
        vals = (f.dyn_depth_mm, t48.dyn_depth_mm, t22.dyn_depth_mm)
        worst.append(vals)
        ok &= abs(vals[0]) > abs(vals[1]) > abs(vals[2]) and max(vals) < 0
    txt = "; ".join(f"{a:+.2f}/{b:+.2f}/{c:+.2f}" for a, b, c in worst)
    out.append(Finding("dynamic depth deviation at 50 mm, free/TA48/TA22 per rate, mm",
                       "|free| > |TA48| > |TA22|, opposite to static (§6.1.8)", txt, ok))

    # --- statics and the load cell
    for obj, (target, t_tol) in STATIC_DEV_MM.items():
        v = rates[obj].depth_deviation_mm
        out.append(Finding(f"static {obj} 50 mm: robot − interferometer depth, mm",
                           f"{target} (Tables 5.1/5.2)", round(v, 3), abs(v - target) <= t_tol))
    v = rates["TA22"].loadcell_minus_scale_kgf
    target, t_tol = STATIC_READING_KGF
    out.append(Finding("static TA22 50 mm: load cell − scale, kgf", "+0.41 (Table 5.1)",
                       round(v, 3), abs(v - target) <= t_tol))
    settle, size = step
    lo, hi = STEP_SETTLE_N
    out.append(Finding(f"load cell after a {size:.0f} N step against a spring: immediate − "
                       "settled, N", "3 N (§6.2.4)", round(settle, 2), lo <= settle <= hi))
    return out


def _ref(o: CaseOutcome) -> float:
    r = _row(o, "none")
    mean_n, pct = r["mean_dev_n"], r["mean_dev_pct"]
    return float(mean_n) / float(pct) * 100.0 if mean_n is not None and pct else math.nan


def _rise(by: dict[tuple[str, float, float], CaseOutcome]) -> float:
    """Mean over the spring setups of (e100 − e80)/(e120 − e80), e the |uncompensated| %; a
    setup whose error falls from 80 to 120 counts as 1 (all of its rise is before 100)."""
    shares = []
    for obj, depth in (("TA22", 50.0), ("TA22", 80.0), ("TA48", 50.0)):
        o = [by.get((obj, depth, r)) for r in (80.0, 100.0, 120.0)]
        if any(x is None for x in o):
            continue
        e = [abs(_val(x, "none", "mean_dev_pct")) for x in o if x is not None]
        total = e[2] - e[0]
        shares.append(1.0 if total <= 0 else min(1.0, (e[1] - e[0]) / total))
    return float(np.mean(shares)) if shares else math.nan


def thesis_check(cfg: PipelineConfig | None = None, *, jobs: int = 2, seed: int = 1,
                 progress: Callable[[str, int, int], None] | None = None) -> ThesisCheck:
    """Every finding of the study beside our figure (module docstring)."""
    cfg = cfg if cfg is not None else PipelineConfig.model_validate({})
    outs = run_thesis_cases(cfg, seed=seed, jobs=jobs, progress=progress)
    sim = cell_params(cfg)
    rep = ThesisCheck(outcomes=outs)
    rep.findings = evaluate_findings(outs, sim, lab_spring_rates(sim), step_settling_n(sim),
                                     cfg.peaks.tolerance_kgf)
    return rep


__all__ = ["Finding", "ThesisCheck", "evaluate_findings", "thesis_check"]
