"""The study's method on the simulated cell: its settings, its reference, its cases.

**The study's method** (:func:`thesis_settings`): the published estimators (diff, ldd, fcfe, kf) on
the raw EGM positions with the nominal Ts = 4 ms, each paired with the force at its own published
lag (``delay_samples``: 1, 2.47, 0, 10.6 samples) — no delay identified from data, no clock
alignment (both streams on their receive times); the tool mass tared at contact with the 5 N
preload on (``tare_mode="contact-dwell"``); no filter inversion, no static gain (1), no compliance
correction. The reference is the lab's (:mod:`loadcomp.analysis.reference`): spring rate (the
static test's, with the interferometer) × the mean interferometer depth at the bottoms; in free air
0 N, the "peak" being the force at the bottom of the stroke (the node's definition; the study does
not define it).

**The cases** (:func:`run_thesis_cases`): the 15 lab cases (:func:`loadcomp.sim.validation_cases`)
run that way, plus the static tests (:func:`lab_spring_rates`) and a step against a spring
(:func:`step_settling_n`); :mod:`loadcomp.analysis.findings` checks them against the study's
figures. The node is used through one function, :func:`run_node`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from loadcomp.analysis.jobs import executor
from loadcomp.analysis.lab import static_rows
from loadcomp.analysis.reference import bottom_depths, case_reference, zero_offset
from loadcomp.analysis.study_figures import accel_measures
from loadcomp.processing.estimation import EstimatorConfig
from loadcomp.processing.estimators import PUBLISHED, make_estimator
from loadcomp.processing.loadcell import LoadCellCalibration
from loadcomp.processing.offline import NodeInputs, NodeResult
from loadcomp.processing.offline import run_node as _run_node
from loadcomp.processing.peaks import detect_cycles, summarize
from loadcomp.processing.settings import NodeSettings
from loadcomp.runtime.config import PipelineConfig
from loadcomp.sim import CellModel, CellParams, cell_params, validation_cases

NOMINAL_TS_S = 0.004
"""The EGM period the study's estimators assumed, s."""
STEP_DEPTH_MM = 50.0
"""Depth of the step against TA22 (the static tests' depth), mm."""


# --------------------------------------------------------------------------- the method
def thesis_settings(cfg: PipelineConfig) -> NodeSettings:
    """The study's implementation as node settings (module docstring)."""
    base = NodeSettings.from_config(cfg)
    return replace(
        base, ts_s=NOMINAL_TS_S,
        estimators=tuple(EstimatorConfig(n, n) for n in PUBLISHED),
        align_clocks=False, delay_matching=True, compliance=None, match_filter_hz=None,
        calibration=LoadCellCalibration(1.0, 0.0, None, base.calibration.rate_hz),
        tare_mode="contact-dwell")


def run_node(inputs: NodeInputs, settings: NodeSettings) -> NodeResult:
    """The one call of the processing node here."""
    return _run_node(inputs, settings)


@dataclass(frozen=True)
class SpringRate:
    """A spring's rate from the lab's static test (interferometer depth), N/mm."""

    rate_n_mm: float
    u_rate_n_mm: float
    depth_deviation_mm: float
    loadcell_minus_scale_kgf: float


def lab_spring_rates(sim: CellParams, seed: int = 7) -> dict[str, SpringRate]:
    """The static spring test (five repetitions at 50 mm) on TA22 and TA48."""
    from loadcomp.processing.static_test import StaticRows, spring_rate

    out = {}
    for i, obj in enumerate(("TA22", "TA48")):
        model = CellModel(sim.model_copy(update={"test_object": obj}))
        rows = static_rows(model, 50.0, 5, np.random.default_rng(seed + i), tare_at_zero=True)
        res = spring_rate(StaticRows.from_sequences(*rows, source=f"simulated static {obj}"),
                          depth="interferometer")
        out[obj] = SpringRate(res.k_n_per_mm, res.u_k_n_per_mm, res.depth_deviation_mm,
                              res.mean_loadcell_kgf - res.mean_scale_kgf)
    return out


# --------------------------------------------------------------------------- one case
@dataclass
class CaseOutcome:
    """One case run the study's way: campaign rows and the measures behind the findings.

    ``accel_excess``: (upward, downward) peak acceleration of the tool (accelerometer) minus the
    generated profile's at the target depth, mm/s² (positive: above). ``accel_dev``: per
    estimator, the mean |estimate − accelerometer| at the accelerometer's peaks, mm/s².
    ``dyn_depth_mm``: mean robot − interferometer depth at the bottoms, mm.
    """

    case: str
    test_object: str
    depth_mm: float
    rate_cpm: float
    rows: list[dict[str, Any]]
    accel_excess: tuple[float, float]
    accel_dev: dict[str, float]
    dyn_depth_mm: float


def _sorted(t_ns: Any, v: Any) -> tuple[Any, Any]:
    o = np.argsort(t_ns, kind="stable")
    return t_ns[o], v[o]


def _row(case: str, est: str, causal: bool | None, s: Any, free: bool) -> dict[str, Any]:
    return {"case": case, "estimator": est, "causal": causal, "correction": None,
            "free_air": free, "n": s.n, "mean_dev_n": s.mean_dev_n,
            "mean_dev_kgf": s.mean_dev_kgf, "mean_dev_pct": s.mean_dev_pct,
            "u95_kgf": s.u95_kgf, "max_abs_dev_kgf": s.max_abs_dev_kgf, "pass": s.passed,
            "method": "thesis", "sensors": "egm+ft"}


def evaluate_case(cfg: PipelineConfig, case: str, seed: int, rates: dict[str, SpringRate]
                  ) -> CaseOutcome:
    """Simulate ``case`` and evaluate it the study's way (module docstring)."""
    from loadcomp.analysis.simulate import case_session, simulate_session

    params = case_session(case, seed, cfg)
    step = params.procedure[0]
    sess = simulate_session(params, cfg, with_raw=False)
    inp = sess.inputs
    st = thesis_settings(cfg)
    res = run_node(inp, st)
    tol = cfg.peaks.tolerance_kgf
    t_p, z_p = res.pose_time_ns, inp.pose.z_mm
    cycles = detect_cycles(t_p, z_p, st.peaks.hysteresis_mm, st.peaks.close_after_ns)
    t_d, disp = _sorted(*sess.ref_depth)
    # zero the interferometer at the contact zero point (the last 0.2 s at rest there)
    first = cycles[0]
    at_zero = np.flatnonzero((t_p >= first.t_top0) & (t_p <= first.t_bottom)
                             & (np.abs(z_p - first.z_ref) < 0.02))
    end = int(t_p[at_zero[-1]]) if len(at_zero) else int(first.t_top0)
    zero, u_zero = zero_offset(t_d, disp, end - 200_000_000, end)
    depth = disp - zero
    free = params.test_object == "free"
    ref_peaks = [p for p in res.peaks[PUBLISHED[0]] if p.counted]
    win = [(c.t_top0, c.t_top1) for c in cycles
           if any(c.t_top0 <= p.time_ns <= c.t_top1 for p in ref_peaks)]
    bottoms = bottom_depths(t_d, depth, win)
    f_ref, u_rel = 0.0, 0.0
    if not free:
        r = rates[params.test_object]
        ref = case_reference(r.rate_n_mm, r.u_rate_n_mm, bottoms, u_zero)
        f_ref, u_rel = ref.force_n, ref.u_rel
    rows: list[dict[str, Any]] = []
    for i, name in enumerate(PUBLISHED):
        use = [p for p in res.peaks[name] if p.counted]
        refs = [f_ref] * len(use)
        if i == 0:
            s = summarize([p.raw_peak_force_n for p in use], refs, free_air=free,
                          tolerance_kgf=tol, reference_u_rel=u_rel)
            rows.append(_row(case, "none", None, s, free))
        s = summarize([p.peak_force_n for p in use], refs, free_air=free, tolerance_kgf=tol,
                      reference_u_rel=u_rel)
        rows.append(_row(case, name, bool(res.estimates[name].causal), s, free))
    # robot (EGM) vs interferometer depth at the bottoms
    enc = np.array([c.z_ref - c.z_bottom for c in cycles
                    if any(c.t_top0 <= p.time_ns <= c.t_top1 for p in ref_peaks)])
    dyn = float(np.nanmean(enc - bottoms)) if len(enc) == len(bottoms) else math.nan
    excess, dev = accel_measures(*sess.ref_accel, win, step.depth_mm, step.rate_cpm,
                                 {n: (e.time_ns, e.a_mm_s2) for n, e in res.estimates.items()})
    return CaseOutcome(case, params.test_object, step.depth_mm, step.rate_cpm, rows, excess,
                       dev, dyn)


def idealised_accel_dev(depth_mm: float, rate_cpm: float, params: CellParams, seed: int = 5,
                        n: int = 30) -> dict[str, float]:
    """The simulation study's setting: eq. 4.1 sampled exactly every 4 ms with the EGM's noise
    and quantisation; each published estimator vs the profile's exact acceleration at its
    peaks (mean |deviation|, mm/s²), over ``n`` compressions after a settling one."""
    w = 2 * math.pi * rate_cpm / 60.0
    per = 60.0 / rate_cpm
    t = np.arange(0.0, (n + 1) * per, NOMINAL_TS_S)
    th = w * t
    z = -(depth_mm / 4.0) * (1.0 - np.cos(th)) ** 2
    a = -(depth_mm / 2.0) * w * w * (np.cos(th) - np.cos(2 * th))
    rng = np.random.default_rng(seed)
    y = z + rng.normal(0.0, params.egm_noise_mm, len(z))
    if params.egm_quantum_mm > 0:
        y = np.rint(y / params.egm_quantum_mm) * params.egm_quantum_mm
    t_ns = np.rint(t * 1e9).astype(np.int64)
    keep = t >= per
    out = {}
    for name in PUBLISHED:
        _, _, ae = make_estimator(name, NOMINAL_TS_S).batch(t_ns, y)
        devs = []
        for c in range(1, n + 1):
            m = np.flatnonzero(keep & (t >= c * per) & (t < (c + 1) * per))
            if len(m) < 3:
                continue
            for k in (m[np.argmax(a[m])], m[np.argmin(a[m])]):
                devs.append(abs(float(ae[k]) - float(a[k])))
        out[name] = float(np.mean(devs))
    return out


# --------------------------------------------------------------------------- campaign
@dataclass(frozen=True)
class _Job:
    cfg_json: str
    case: str
    seed: int
    rates: tuple[tuple[str, SpringRate], ...]


def _run_job(job: _Job) -> CaseOutcome:
    cfg = PipelineConfig.model_validate_json(job.cfg_json)
    return evaluate_case(cfg, job.case, job.seed, dict(job.rates))


def run_thesis_cases(cfg: PipelineConfig, cases: Sequence[str] | None = None, *, seed: int = 1,
                     jobs: int = 2, progress: Callable[[str, int, int], None] | None = None
                     ) -> list[CaseOutcome]:
    """Every case the study's way (in parallel over ``jobs`` processes)."""
    names = list(cases) if cases is not None else validation_cases()
    rates = lab_spring_rates(cell_params(cfg))
    cfg_json = cfg.model_dump_json()
    jl = [_Job(cfg_json, c, seed + i, tuple(sorted(rates.items()))) for i, c in enumerate(names)]
    out: list[CaseOutcome] = []
    if progress:
        progress("cases (the study's method)", 0, len(jl))
    with executor(jobs) as ex:
        for r in ex.map(_run_job, jl):
            out.append(r)
            if progress:
                progress("cases (the study's method)", len(out), len(jl))
    return out


def thesis_rows(outcomes: Sequence[CaseOutcome]) -> list[dict[str, Any]]:
    """The campaign rows of the study's method (``"method": "thesis"``)."""
    return [r for o in outcomes for r in o.rows]


def run_thesis_campaign(cfg: PipelineConfig, *, cases: Sequence[str] | None = None, seed: int = 1,
                        jobs: int = 2, progress: Callable[[str, int, int], None] | None = None
                        ) -> list[dict[str, Any]]:
    """The cases run the study's way (:mod:`loadcomp.analysis.thesis`): its rows."""
    return thesis_rows(run_thesis_cases(cfg, cases, seed=seed, jobs=jobs, progress=progress))


def step_settling_n(sim: CellParams, depth_mm: float = STEP_DEPTH_MM) -> tuple[float, float]:
    """A fast move to ``depth_mm`` on TA22, held: (immediate − settled reading, N; the step)."""
    p = sim.model_copy(update={"test_object": "TA22"})
    model = CellModel.step_test(p, depth_mm, hold_s=8.0)
    fa = model.ft_arrays()
    fz = model.ft_newtons(fa.counts)[:, 2]
    t_arr = model.plan_to_true_s(p.idle_before_s + p.settle_s + p.approach_s
                                 + p.contact_dwell_s + 0.25)
    rest = float(np.mean(fz[(fa.t_s > 1.0) & (fa.t_s < p.idle_before_s - 0.2)]))
    imm = float(np.mean(fz[(fa.t_s > t_arr + 0.3) & (fa.t_s < t_arr + 0.8)]))
    end = t_arr + 8.0
    settled = float(np.mean(fz[(fa.t_s > end - 1.0) & (fa.t_s < end)]))
    return imm - settled, imm - rest


__all__ = ["CaseOutcome", "SpringRate", "evaluate_case", "idealised_accel_dev",
           "lab_spring_rates", "run_node", "run_thesis_campaign", "run_thesis_cases",
           "step_settling_n", "thesis_rows", "thesis_settings"]
