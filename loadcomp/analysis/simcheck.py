"""Fidelity check of the simulated cell against figures measured on the real cell.

``run_simcheck()`` simulates the validation cases (TA22 at 50 and 80 mm, TA48 at 50 mm, free air
at 50 and 80 mm; each at 80, 100 and 120 cpm; 60 compressions, the last 30 counted) and the static
tests, and returns every figure beside its target. It looks at the cell itself (the tared
reading against the simulator's true contact force); ``loadcomp thesis-check``
(:mod:`loadcomp.analysis.thesis`) runs the study's method against the lab's reference.

What drives the uncompensated peak-force error (3–8 % on the real cell, §6.1.1): the tared
reading is F_contact − m·a, and at the bottom of a compression the contact force peaks while the
tool's upward acceleration peaks too (4π²f²·d for eq. 4.1), so the error is ≈ m·a/(k·d): it grows
with f² and with 1/k (TA48 above TA22), less the load cell's +0.56 % gain and plus the box
filter's rounding of the peak. The controller's path planner limits the bottom's upward
acceleration of fast deep strokes (:mod:`loadcomp.sim.controller`), so the rise with rate is
mostly from 80 to 100 cpm and TA22 at 80 mm is lower at 120 than at 100 cpm (§5.5, §6.1.8):
these two figures replace the earlier "largest at 120 cpm" target.

The static figures come from :meth:`CellModel.static_state` (robot holding still at 50 mm
encoder depth): the encoder-vs-true depth deviation (the arm's deflection and backlash,
Tables 5.1/5.2) and the tared reading above the true force (the scale), i.e. the gain error.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from loadcomp.sim import KGF_N, CellModel, CellParams, case_params
from loadcomp.sim.cases import VALIDATION_RATES_CPM, case_name

COUNTED = 30
"""Compressions counted per case (the last ones, after the regulator has settled)."""

ERROR_TARGET_PCT = (2.0, 8.0)
DEVIATION_TARGETS_MM = {"TA22": (0.85, 0.05), "TA48": (0.34, 0.05)}
STATIC_READING_TARGET_KGF = (0.41, 0.03)
SETTLE_TARGET = (15, 22)


@dataclass
class CaseResult:
    """Peak-force figures of one dynamic case (over the counted compressions).

    ``error_pct``: mean of (tared reading peak − true contact force peak)/true peak × 100 (negative:
    the reading is low); ``error_min_pct``/``error_max_pct``: its extremes; ``true_peak_n``: mean
    true peak, N; ``reading_peak_n``: mean tared reading peak, N; ``inertial_nominal_n``:
    m·4π²f²·d for the target depth, N; ``dip_n``: mean tared reading minimum per compression
    (free air: the inertial force at the bottom, N).
    """

    case: str
    test_object: str
    depth_mm: float
    rate_cpm: float
    error_pct: float | None
    error_min_pct: float | None
    error_max_pct: float | None
    true_peak_n: float
    reading_peak_n: float
    dip_n: float
    inertial_nominal_n: float
    inertial_true_n: float

    def error_pct_or0(self) -> float:
        """``error_pct`` (0 for free air)."""
        return self.error_pct if self.error_pct is not None else 0.0


@dataclass
class Figure:
    """One figure beside its target: ``target`` as text, ``lo``…``hi`` the accepted range (None
    for information only, then ``ok`` is None too)."""

    name: str
    value: float
    unit: str
    target: str
    lo: float | None
    hi: float | None
    ok: bool | None


def _fig(name: str, value: float, unit: str, lo: float, hi: float, target: str = "") -> Figure:
    return Figure(name, float(value), unit, target or f"{lo:g} … {hi:g}", lo, hi,
                  bool(lo <= value <= hi))


@dataclass
class SimCheckReport:
    """All figures of a sim-check run; ``ok``: every target holds."""

    figures: list[Figure] = field(default_factory=list)
    cases: list[CaseResult] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return all(f.ok is not False for f in self.figures)

    def to_dict(self) -> dict[str, object]:
        return {"ok": self.ok, "figures": [asdict(f) for f in self.figures],
                "cases": [asdict(c) for c in self.cases]}


def evaluate_case(params: CellParams, name: str = "", counted: int = COUNTED) -> CaseResult:
    """Simulate one case and measure its peak-force error over the last ``counted`` compressions.

    Tare: mean reading over the idle before the test (free air, at rest). Per compression window
    (plan times shifted by the servo delay): tared reading maximum vs true contact force maximum.
    """
    model = CellModel(params)
    fa = model.ft_arrays()
    fz = model.ft_newtons(fa.counts)[:, 2]
    rest = (fa.t_s >= 0.5) & (fa.t_s < params.idle_before_s - 0.1)
    tared = fz - float(fz[rest].mean())
    truth = fa.truth.contact_force_n
    comps = [c for c in model.compressions() if c.complete][-counted:]
    errs, peaks, reads, dips, inert = [], [], [], [], []
    for c in comps:
        lo, hi = np.searchsorted(fa.t_s, [model.plan_to_true_s(c.t_start_s) + params.servo_delay_s,
                                          model.plan_to_true_s(c.t_end_s) + params.servo_delay_s])
        tp = float(truth[lo:hi].max())
        rp = float(tared[lo:hi].max())
        peaks.append(tp)
        reads.append(rp)
        dips.append(float(tared[lo:hi].min()))
        inert.append(params.tool_mass_kg * float(fa.truth.a_true_mm_s2[lo:hi].max()) * 1e-3)
        if tp > 0:
            errs.append((rp - tp) / tp * 100.0)
    step = params.procedure[0]
    f_hz = step.rate_cpm / 60.0
    return CaseResult(
        case=name, test_object=params.test_object, depth_mm=step.depth_mm, rate_cpm=step.rate_cpm,
        error_pct=float(np.mean(errs)) if params.test_object != "free" and errs else None,
        error_min_pct=float(np.min(errs)) if params.test_object != "free" and errs else None,
        error_max_pct=float(np.max(errs)) if params.test_object != "free" and errs else None,
        true_peak_n=float(np.mean(peaks)), reading_peak_n=float(np.mean(reads)),
        dip_n=float(np.mean(dips)), inertial_true_n=float(np.mean(inert)),
        inertial_nominal_n=params.tool_mass_kg * 4 * math.pi**2 * f_hz**2 * step.depth_mm * 1e-3)


def _settle_index(params: CellParams, tol: float = 0.02) -> tuple[int, float]:
    """(first compression index from which the encoder depth stays within ``tol`` of the target,
    first compression's reached depth / target)."""
    model = CellModel(params)
    comps = model.compressions()
    rel = np.array([c.reached_encoder_depth_mm / c.target_depth_mm for c in comps])
    bad = np.nonzero(np.abs(rel - 1.0) > tol)[0]
    return (int(bad[-1]) + 1 if len(bad) else 0), float(rel[0])


def run_simcheck(base: CellParams | None = None) -> SimCheckReport:
    """Run every check with ``base`` params (default: the model defaults)."""
    b = base if base is not None else CellParams()
    rep = SimCheckReport()
    setups = [("TA22", 50.0), ("TA22", 80.0), ("TA48", 50.0), ("free", 50.0), ("free", 80.0)]
    results: dict[tuple[str, float, float], CaseResult] = {}
    lo, hi = ERROR_TARGET_PCT
    for obj, depth in setups:
        for rate in VALIDATION_RATES_CPM:
            name = case_name(obj, depth, rate)
            r = evaluate_case(case_params(name, b), name)
            results[(obj, depth, rate)] = r
            rep.cases.append(r)
            if r.error_pct is not None:
                mag = -r.error_pct
                rep.figures.append(_fig(f"{name}: peak-force error (reading low)", mag, "%",
                                        lo, hi))
            else:
                rep.figures.append(Figure(
                    f"{name}: tared reading at the bottom (inertia)", r.dip_n, "N",
                    f"info: −m·a_true {-r.inertial_true_n:.1f}, −m·4π²f²d "
                    f"{-r.inertial_nominal_n:.1f}", None, None, None))
    shares = []
    for o, d in setups:
        if o == "free":
            continue
        e = [-results[(o, d, r)].error_pct_or0() for r in VALIDATION_RATES_CPM]
        shares.append(1.0 if e[2] <= e[0] else min(1.0, (e[1] - e[0]) / (e[2] - e[0])))
    rep.figures.append(_fig("share of the 80→120 cpm rise that is 80→100 (mean over the spring "
                            "setups)", float(np.mean(shares)), "", 0.5, 1.0, "> 0.5 (mostly)"))
    drop = (-results[("TA22", 80.0, 120.0)].error_pct_or0()
            + results[("TA22", 80.0, 100.0)].error_pct_or0())
    rep.figures.append(_fig("TA22 80 mm: error at 120 − at 100 cpm", drop, "%", -100.0, 0.0,
                            "< 0 (a decrease)"))
    softer = all(-results[("TA48", 50.0, r)].error_pct_or0()
                 > -results[("TA22", 50.0, r)].error_pct_or0() for r in VALIDATION_RATES_CPM)
    rep.figures.append(_fig("softer spring (TA48) larger than TA22 at 50 mm", float(softer),
                            "bool", 1, 1, "yes"))
    for obj, (target, tol) in DEVIATION_TARGETS_MM.items():
        st = CellModel(b.model_copy(update={"test_object": obj})).static_state(50.0)
        rep.figures.append(_fig(f"{obj} 50 mm static: encoder − true depth", st.deviation_mm,
                                "mm", target - tol, target + tol, f"{target:g} ± {tol:g}"))
    st = CellModel(b.model_copy(update={"test_object": "TA22"})).static_state(50.0)
    above = (st.reading_tared_n - st.contact_force_n) / KGF_N
    t, tol = STATIC_READING_TARGET_KGF
    rep.figures.append(_fig("TA22 50 mm static: reading above the scale", above, "kgf",
                            t - tol, t + tol, f"{t:g} ± {tol:g}"))
    n, first = _settle_index(case_params("TA22-50mm-100cpm", b))
    s_lo, s_hi = SETTLE_TARGET
    rep.figures.append(_fig("regulator: compressions to settle within 2 % (TA22 50 mm "
                            "100 cpm)", float(n), "", s_lo, s_hi))
    rep.figures.append(_fig("regulator: first compression depth / target", first, "",
                            0.0, 0.85, "< 0.85 (shallow)"))
    return rep
