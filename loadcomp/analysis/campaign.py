"""``loadcomp campaign``: the lab's validation cases on the simulated cell, via the offline path.

Steps (all deterministic; seeds fixed per case):

1. **Static calibration** as the lab does it (:func:`loadcomp.analysis.lab.static_calibration`):
   the simulated cell's static spring test on TA22 → the load-cell gain; static tests at 5…85 mm
   → the arm's deflection table δ(F) (compliance), with the linear C of the 50 mm test beside it.
2. **Identification** (:func:`identify_cell`): the calibration procedure (``calibration``:
   free-air compressions over 30–80 mm and 60–140 cpm, its own seed, never a case) → the EGM
   period, the load cell's low-pass, the tool mass and the arm's mode
   (:func:`loadcomp.calibration.cell.identify_free_air`); then, with those, every estimator's
   lag D fitted to F_mes = −m·a with zero delays (:func:`loadcomp.calibration.delay.fit_delays`)
   on a single-rate free-air session (80 mm, 120 cpm, 20 compressions, its own seed: the
   harmonic estimators need one rate); the load cell's settling from the procedure's spring
   step (``calibration-step``: TA22, a rapid 50 mm press and a 300 s hold, its own seed;
   :func:`loadcomp.calibration.settling.identify_settling`: the settling and the creep),
   inverted in every case.
3. **Cases**: free air 50/80 mm, TA22 50/80 mm, TA48 50 mm, each at 80/100/120 cpm, 60
   compressions, the last 30 counted; every case simulated (:mod:`loadcomp.analysis.simulate`:
   physics, stream latency and jitter, RWS polling) and run through the node with every
   estimator side by side (harmonic ones get the case's rate); rows per case: uncompensated and
   each estimator.
4. **Ablations**: the best causal estimator (smallest worst-case |mean deviation|) and the
   published ``kf`` (which lags ≈ 11 samples, so delay matching shows) again, with one
   correction switched off at a time (:data:`CORRECTIONS`).
5. **Free-air reference** (``free_air_reference``, off by default): each case again, less the
   mean deviation of a free-air run of its motion (:mod:`loadcomp.analysis.free_air_ref`).

Everything runs over ``jobs`` processes (default 2; 1: all in this one): first every simulation
(the calibration's runs, then the cases' and the reference runs'), so that the cases' go on while
this process calibrates the cell; then the node over each case (a case is simulated once for its
main run and its ablations). The same rows as one process.

Rows: ``case``, ``estimator`` (``none``: uncompensated), ``causal``, ``correction`` (None: all
on), ``n``, ``mean_dev_n``, ``mean_dev_kgf``, ``mean_dev_pct`` (null in free air), ``u95_kgf``,
``pass``, ``method`` (``loadcomp``; ``thesis`` for
:func:`loadcomp.analysis.thesis.run_thesis_campaign`, the study's method), ``sensors``
(``egm+ft``; ``egm+ft+accel`` for an estimator that fuses the tool accelerometer, ``accel_kf``,
``accel_kfl``).
The best causal estimator (ablations, the target) is chosen among the ``egm+ft`` ones; the best
fused one is reported beside it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from loadcomp.analysis.free_air_ref import (
    REFERENCE_SEED,
    corrected_rows,
    print_reference,
    reference_cases,
)
from loadcomp.analysis.jobs import Here, executor
from loadcomp.analysis.lab import StaticCalibration, static_calibration
from loadcomp.calibration.cell import CellIdentification
from loadcomp.calibration.procedure import calibrate_cell, uncalibrated
from loadcomp.processing.estimation import EstimatorConfig
from loadcomp.processing.estimators import EGM_FT, EGM_FT_ACCEL
from loadcomp.processing.estimators import sensors as sensors_of
from loadcomp.processing.offline import NodeInputs, NodeResult, run_node
from loadcomp.processing.peaks import KGF_N, summarize
from loadcomp.processing.settings import NodeSettings
from loadcomp.runtime.calibration_file import CalibrationFile
from loadcomp.runtime.config import PipelineConfig
from loadcomp.sim import CellParams, cell_params, validation_cases
from loadcomp.sim.cases import CALIBRATION_STEP_CASE

#: What each ablation switches off (name → settings transform).
CORRECTIONS: dict[str, Callable[[NodeSettings], NodeSettings]] = {
    "tare-with-preload": lambda s: replace(s, tare_mode="contact-dwell"),
    "no-gain-calibration": lambda s: replace(
        s, calibration=replace(s.calibration, gain=1.0, offset_n=0.0)),
    "no-filter-inversion": lambda s: replace(s, calibration=replace(s.calibration,
                                                                    filter_hz=None)),
    "no-settling-inversion": lambda s: replace(s, calibration=replace(
        s.calibration, settle_fraction=0.0, creep_fraction=0.0)),
    "filter-like-with-like": lambda s: replace(
        s, calibration=replace(s.calibration, filter_hz=None),
        match_filter_hz=s.calibration.filter_hz),
    "no-compliance-correction": lambda s: replace(s, compliance=None),
    "no-time-alignment": lambda s: replace(s, align_clocks=False),
    "no-delay-matching": lambda s: replace(s, delay_matching=False),
}

DEFAULT_ESTIMATORS = ("diff", "ldd", "fcfe", "kf", "kf_ss", "savgol", "harmonic", "harmonic_kf",
                      "arm", "rts", "accel_kf", "accel_kfl")
RATE_PARAM = ("harmonic", "harmonic_kf")
CALIBRATION_CASE = "calibration"
IDENTIFY_CASE = "free-80mm-120cpm-20x"
IDENTIFY_SEED = 1000


# --------------------------------------------------------------------------- estimators
def estimator_configs(names: Sequence[str], rate_cpm: float | None,
                      delays: dict[str, float] | None = None,
                      arm: tuple[tuple[str, Any], ...] = ()) -> list[EstimatorConfig]:
    """Configs of ``names``; harmonic estimators get ``rate_cpm``, ``arm`` the identified mode
    (``arm``: its params); delays (samples) if given."""
    out = []
    for n in names:
        params: tuple[tuple[str, Any], ...] = ()
        if n in RATE_PARAM and rate_cpm is not None:
            params = (("rate_cpm", float(rate_cpm)),)
        elif n == "arm":
            params = arm
        out.append(EstimatorConfig(n, n, params, None if delays is None else delays.get(n)))
    return out


def _session(cfg: PipelineConfig, case: str, seed: int) -> tuple[NodeInputs, CellParams]:
    from loadcomp.analysis.simulate import case_session, simulate_session

    params = case_session(case, seed, cfg)
    return simulate_session(params, cfg, with_raw=False).inputs, params


def _simulated(cfg_json: str, case: str, seed: int) -> tuple[NodeInputs, CellParams]:
    """:func:`_session` on the cell of ``cfg_json`` (a pipeline's JSON: a pool job)."""
    return _session(PipelineConfig.model_validate_json(cfg_json), case, seed)


def _static(cfg_json: str) -> StaticCalibration:
    """The static calibration of the uncalibrated cell of ``cfg_json`` (a pool job)."""
    return static_calibration(cell_params(PipelineConfig.model_validate_json(cfg_json)))


CALIBRATION_RUNS = ((CALIBRATION_STEP_CASE, IDENTIFY_SEED + 2),
                    (CALIBRATION_CASE, IDENTIFY_SEED + 1), (IDENTIFY_CASE, IDENTIFY_SEED))
"""The calibration's own runs (case, seed), none a case: the procedure's spring step (the
longest, so first), its free-air run and the delay run."""


@dataclass(frozen=True)
class CalibrationRuns:
    """What :func:`simulated_calibration` measures on: the static tests and the
    :data:`CALIBRATION_RUNS`' streams."""

    static: StaticCalibration
    step: NodeInputs
    free_air: NodeInputs
    delay_run: NodeInputs
    delay_rate_cpm: float  # the delay run's rate (the harmonic estimators are fitted to it)

    @classmethod
    def submitted(cls, ex: Executor, cfg: PipelineConfig) -> Callable[[], CalibrationRuns]:
        """Simulate them in ``ex``; the call waits for them."""
        cfg0 = uncalibrated(cfg).model_dump_json()
        static = ex.submit(_static, cfg0)
        runs = [ex.submit(_simulated, cfg0, c, s) for c, s in CALIBRATION_RUNS]

        def done() -> CalibrationRuns:
            (step, _), (free_air, _), (delay, params) = (f.result() for f in runs)
            return cls(static.result(), step, free_air, delay, params.procedure[0].rate_cpm)
        return done


def simulated_calibration(cfg: PipelineConfig, names: Sequence[str], *, rank: bool = True,
                          runs: CalibrationRuns | None = None
                          ) -> tuple[CalibrationFile, CellIdentification]:
    """The simulated cell calibrated as a lab would (steps 1–2): the static tests, the
    calibration procedure's free-air run, its spring step and the delay run, each with its own
    seed, none a case; :func:`loadcomp.calibration.procedure.calibrate_cell` turns them into the
    calibration file (``rank``: with the estimators ranked on the free-air run). ``runs``: those
    runs when already simulated (:meth:`CalibrationRuns.submitted`), else simulated here."""
    cfg0 = uncalibrated(cfg)
    if runs is None:
        runs = CalibrationRuns.submitted(Here(), cfg)()
    cal = runs.static
    return calibrate_cell(
        NodeSettings.from_config(cfg0), cal.gain, cal.u_gain, cal.table, runs.free_air,
        estimator_configs(names, runs.delay_rate_cpm), delay_run=runs.delay_run,
        configured_filter_hz=cfg0.compensator.loadcell_filter_hz, cell=cfg0.cell,
        sources={"static": "analysis.lab.static_calibration (simulated static tests, seed 7)",
                 "free_air": f"simulated {CALIBRATION_CASE}, seed {IDENTIFY_SEED + 1}",
                 "delay_run": f"simulated {IDENTIFY_CASE}, seed {IDENTIFY_SEED}",
                 "step": f"simulated {CALIBRATION_STEP_CASE}, seed {IDENTIFY_SEED + 2}"},
        step=runs.step, rank=rank)


# --------------------------------------------------------------------------- cases
def _rows_for(case: str, res: NodeResult, correction: str | None, only: str | None,
              tol: float) -> list[dict[str, Any]]:
    rows = []
    raw_done = correction is not None
    sensors = {e.label: sensors_of(e.name) for e in res.settings.estimators}
    for name, peaks in res.peaks.items():
        if only is not None and name != only:
            continue
        use = [p for p in peaks if p.counted and p.HasField("reference_force_n")]
        free = bool(use) and all(p.free_air for p in use)
        refs = [p.reference_force_n for p in use]
        causal = bool(res.estimates[name].causal)
        if not raw_done:
            s = summarize([p.raw_peak_force_n for p in use], refs, free_air=free,
                          tolerance_kgf=tol)
            rows.append(_row(case, "none", None, None, s, free, EGM_FT))
            raw_done = True
        s = summarize([p.peak_force_n for p in use], refs, free_air=free, tolerance_kgf=tol)
        rows.append(_row(case, name, causal, correction, s, free, sensors[name]))
    return rows


def _row(case: str, est: str, causal: bool | None, correction: str | None, s: Any,
         free: bool, sensors: str) -> dict[str, Any]:
    return {"case": case, "estimator": est, "causal": causal, "correction": correction,
            "free_air": free, "n": s.n, "mean_dev_n": s.mean_dev_n,
            "mean_dev_kgf": s.mean_dev_kgf, "mean_dev_pct": s.mean_dev_pct,
            "u95_kgf": s.u95_kgf, "max_abs_dev_kgf": s.max_abs_dev_kgf, "pass": s.passed,
            "method": "loadcomp", "sensors": sensors}


@dataclass(frozen=True)
class _Job:
    settings: NodeSettings
    case: str
    rate_cpm: float
    names: tuple[str, ...]
    delays: tuple[tuple[str, float], ...]
    arm: tuple[tuple[str, Any], ...]
    ablate: tuple[str, ...]
    corrections: tuple[str, ...]
    tol: float
    inputs: NodeInputs  # the case's simulated streams


def _run_case(job: _Job) -> list[dict[str, Any]]:
    """One case: every estimator with all corrections on (no ``ablate``), or the ablated
    estimators with one correction off at a time."""
    delays = dict(job.delays)
    rows: list[dict[str, Any]] = []
    if not job.ablate:
        st = job.settings.with_estimators(
            estimator_configs(job.names, job.rate_cpm, delays, job.arm))
        rows += _rows_for(job.case, run_node(job.inputs, st), None, None, job.tol)
    else:
        st = job.settings.with_estimators(
            estimator_configs(job.ablate, job.rate_cpm, delays, job.arm))
        for corr in job.corrections:
            res = run_node(job.inputs, CORRECTIONS[corr](st))
            for name in job.ablate:
                rows += _rows_for(job.case, res, corr, name, job.tol)
    return rows


@dataclass
class CampaignResult:
    rows: list[dict[str, Any]]
    calibration: StaticCalibration
    identification: CellIdentification
    delays: dict[str, float]
    best: str
    cases: list[str]
    estimators: list[str]
    ablated: list[str]
    reference_rows: list[dict[str, Any]] = field(default_factory=list)
    """With ``free_air_reference``: the case rows less their free-air reference run's
    (:mod:`loadcomp.analysis.free_air_ref`)."""

    def target_met(self) -> bool:
        """Best causal ≤ 0.4 kgf in every case and ≤ 0.2 kgf in free air (all corrections)."""
        for r in self.rows:
            if r["estimator"] == self.best and r["correction"] is None:
                lim = 0.2 if r["free_air"] else 0.4
                if r["mean_dev_kgf"] is None or abs(r["mean_dev_kgf"]) > lim:
                    return False
        return True


def best_causal(rows: Sequence[dict[str, Any]], sensors: str = EGM_FT) -> str:
    """The causal estimator with the smallest worst-case |mean deviation| over the cases, among
    those using ``sensors`` only."""
    worst: dict[str, float] = {}
    for r in rows:
        if (r["correction"] is None and r["causal"] and r["mean_dev_kgf"] is not None
                and r.get("sensors", EGM_FT) == sensors):
            worst[r["estimator"]] = max(worst.get(r["estimator"], 0.0), abs(r["mean_dev_kgf"]))
    if not worst:
        raise ValueError("no causal estimator produced counted peaks")
    return min(worst, key=lambda k: worst[k])


def run_campaign(cfg: PipelineConfig, *, cases: Sequence[str] | None = None,
                 estimators: Sequence[str] = DEFAULT_ESTIMATORS, seed: int = 1, jobs: int = 2,
                 ablate: Sequence[str] | None = None, corrections: Sequence[str] | None = None,
                 progress: Callable[[str, int, int], None] | None = None,
                 free_air_reference: bool = False) -> CampaignResult:
    """The whole campaign (module docstring); ``progress(stage, done, total)``;
    ``free_air_reference``: also each case less a free-air run of its motion
    (:mod:`loadcomp.analysis.free_air_ref`)."""
    cases = list(cases) if cases is not None else validation_cases()
    corr = tuple(corrections) if corrections is not None else tuple(CORRECTIONS)
    tol = cfg.peaks.tolerance_kgf
    refs = reference_cases(cases) if free_air_reference else []
    total = len(cases) * 2 + len(refs)
    done = 0
    cfg_json = cfg.model_dump_json()
    with executor(jobs) as ex:
        # every simulation first: the cases' run on while the cell is calibrated here
        if progress:
            progress("calibrating the cell (static tests, calibration procedure, delays)", 0, 1)
        cal_runs = CalibrationRuns.submitted(ex, cfg)
        sims = {(c, s): ex.submit(_simulated, cfg_json, c, s) for c, s in (
            *((c, seed + i) for i, c in enumerate(cases)),
            *((c, REFERENCE_SEED + i) for i, c in enumerate(refs)))}
        runs = cal_runs()
        calfile, ident = simulated_calibration(cfg, estimators, rank=False,  # its cases rank
                                               runs=runs)
        delays = dict(calfile.delays_samples)
        dl = tuple(sorted(delays.items()))
        arm = ident.arm_config().params

        def job(case: str, s: int, ablate: tuple[str, ...] = (),
                corrections: tuple[str, ...] = ()) -> _Job:
            inp, params = sims[case, s].result()
            return _Job(ident.settings, case, params.procedure[0].rate_cpm, tuple(estimators),
                        dl, arm, ablate, corrections, tol, inp)

        def run(jobs_list: list[_Job], stage: str) -> list[dict[str, Any]]:
            nonlocal done
            out: list[dict[str, Any]] = []
            for f in [ex.submit(_run_case, j) for j in jobs_list]:
                out.extend(f.result())
                done += 1
                if progress:
                    progress(stage, done, total)
            return out

        rows = run([job(c, seed + i) for i, c in enumerate(cases)], "cases")
        best = best_causal(rows)
        ref_rows: list[dict[str, Any]] = []
        if refs:
            ref = run([job(c, REFERENCE_SEED + i) for i, c in enumerate(refs)],
                      "free-air reference runs")
            ref_rows = corrected_rows(rows, ref, tol)
        if ablate is None:
            ablate = [best] + (["kf"] if "kf" in estimators and best != "kf" else [])
        abl_names = tuple(ablate)
        if abl_names and corr:
            rows += run([job(c, seed + i, abl_names, corr) for i, c in enumerate(cases)],
                        f"ablations ({', '.join(abl_names)})")
    return CampaignResult(rows, runs.static, ident, delays, best, cases, list(estimators),
                          list(abl_names) if abl_names and corr else [], ref_rows)


# --------------------------------------------------------------------------- output
def _cell(r: dict[str, Any] | None, tol: float) -> str:
    if r is None or r["mean_dev_kgf"] is None:
        return "—"
    v = r["mean_dev_kgf"]
    pct = "" if r["mean_dev_pct"] is None else f" {r['mean_dev_pct']:+.2f}%"
    mark = "[green]✓[/green]" if abs(v) <= tol else "[red]✗[/red]"
    return f"{v:+.3f}{pct} {mark}"


def print_campaign(res: CampaignResult, tol: float, console: Any = None) -> None:
    from rich.console import Console
    from rich.table import Table

    con = console or Console()
    idx = {(r["case"], r["estimator"], r["correction"]): r for r in res.rows}
    t = Table(title="Validation campaign: mean peak deviation, kgf (and % of reference) — "
                    "last 30 of 60 compressions",
              caption=f"✓: |mean| ≤ {tol:g} kgf; free air: force at the bottom, reference "
                      "0 N; * non-causal (replay only)")
    t.add_column("case")
    t.add_column("uncompensated", justify="right")
    for e in res.estimators:
        causal = next((r["causal"] for r in res.rows if r["estimator"] == e), True)
        t.add_column(e + ("" if causal else "*"), justify="right")
    for c in res.cases:
        t.add_row(c, _cell(idx.get((c, "none", None)), tol),
                  *[_cell(idx.get((c, e, None)), tol) for e in res.estimators])
    con.print(t)
    for est in res.ablated:
        a = Table(title=f"What each correction buys: {est} with one correction off, kgf")
        a.add_column("case")
        a.add_column("all on", justify="right")
        for k in CORRECTIONS:
            a.add_column(k, justify="right")
        for c in res.cases:
            a.add_row(c, _cell(idx.get((c, est, None)), tol),
                      *[_cell(idx.get((c, est, k)), tol) for k in CORRECTIONS])
        con.print(a)
    d = ", ".join(f"{k} {v:.2f}" for k, v in res.delays.items())
    con.print(f"static calibration: load-cell gain {res.calibration.gain:.5f} "
              f"(u {res.calibration.u_gain:.1e}), linear compliance "
              f"{res.calibration.compliance_mm_per_kgf:.4f} mm/kgf, deflection table of "
              f"{len(res.calibration.table)} loads")
    i = res.identification
    con.print(f"identified on {CALIBRATION_CASE} (seed {IDENTIFY_SEED + 1}): EGM period "
              f"{i.egm.period_s * 1e3:.4f} ms, box tick {1 / i.ft_tick.period_s:.1f} Hz, "
              f"load-cell filter {i.filter.stages} section(s) −3 dB at {i.filter.cutoff_hz:.2f} "
              f"Hz (box reports {i.filter.reported_hz:g} Hz), tool {i.tool_mass_kg:.3f} kg, "
              f"arm mode {i.arm.f_hz:.2f} Hz ζ {i.arm.zeta:.3f} (free-air residual "
              f"{i.arm.rms_n:.2f} N, rigid {i.arm.rms_rigid_n:.2f} N)")
    se = i.settings.calibration
    con.print(f"settling identified on {CALIBRATION_STEP_CASE} (seed {IDENTIFY_SEED + 2}): "
              f"{se.settle_fraction * 100:.3f} % of a load change, τ {se.settle_time_s} s; creep "
              + (f"{se.creep_fraction * 100:.4f} %, τ {se.creep_time_s} s"
                 if se.creep_time_s is not None else "not resolved")
              if se.settle_time_s is not None else "settling: not identified, not inverted")
    con.print(f"identified delays on {IDENTIFY_CASE} (seed {IDENTIFY_SEED}; samples of "
              f"{i.egm.period_s * 1e3:.3f} ms): {d}")
    verdict = "[green]met[/green]" if res.target_met() else "[red]NOT met[/red]"
    worst = max((abs(r["mean_dev_kgf"]) for r in res.rows
                 if r["estimator"] == res.best and r["correction"] is None
                 and r["mean_dev_kgf"] is not None), default=math.nan)
    con.print(f"target (best causal ≤ 0.4 kgf everywhere, ≤ 0.2 kgf in free air): {verdict} — "
              f"best causal estimator {res.best}, worst case |mean| {worst:.3f} kgf")
    fused = [r for r in res.rows if r.get("sensors") == EGM_FT_ACCEL and r["causal"]
             and r["correction"] is None and r["mean_dev_kgf"] is not None]
    if fused:
        bf = best_causal(fused, EGM_FT_ACCEL)
        wf = max(abs(r["mean_dev_kgf"]) for r in fused if r["estimator"] == bf)
        ok = "[green]met[/green]" if wf <= 0.1 else "[red]NOT met[/red]"
        con.print(f"with the tool accelerometer ({EGM_FT_ACCEL}, moonshot ≤ 0.1 kgf everywhere): "
                  f"{ok} — best {bf}, worst case |mean| {wf:.3f} kgf")
    if res.reference_rows:
        print_reference(res.reference_rows, res.cases, ["none", *res.estimators],
                        best_causal(res.reference_rows), tol, con)


def plot_campaign(res: CampaignResult, out_dir: str, tol: float) -> list[str]:
    """Deviation charts like the lab's: per estimator and case; per ablation."""
    from pathlib import Path

    from loadcomp.analysis.figures import png

    out = Path(out_dir)
    idx = {(r["case"], r["estimator"], r["correction"]): r for r in res.rows}
    files = []
    series: list[tuple[str, str | None]] = [("none", None)]
    series += [(e, None) for e in res.estimators]
    charts: list[tuple[str, str, list[tuple[str, str | None]]]] = [
        ("campaign_estimators.png", "Mean peak deviation per case", series)]
    for est in res.ablated:
        abl: list[tuple[str, str | None]] = [(est, None)]
        abl += [(est, k) for k in CORRECTIONS]
        charts.append((f"campaign_ablations_{est}.png", f"{est}: one correction off at a time",
                       abl))
    for fname, title, ser in charts:
        p = out / fname
        with png(p, figsize=(12, 6)) as (_fig, ax):
            x = np.arange(len(res.cases))
            w = 0.8 / len(ser)
            for i, (e, corr) in enumerate(ser):
                vals = [idx.get((c, e, corr), {}).get("mean_dev_kgf") for c in res.cases]
                v = np.array([np.nan if a is None else a for a in vals])
                label = (corr or "all on") if "ablations" in fname else (
                    "uncompensated" if e == "none" else e)
                ax.bar(x + (i - len(ser) / 2) * w + w / 2, v, w, label=label)
            ax.axhspan(-tol, tol, color="green", alpha=0.12, label=f"±{tol:g} kgf")
            ax.axhline(0, color="k", lw=0.5)
            ax.set_xticks(x)
            ax.set_xticklabels(res.cases, rotation=45, ha="right", fontsize=8)
            ax.set_ylabel("mean peak deviation, kgf")
            ax.set_title(title)
            ax.set_yscale("symlog", linthresh=0.5)
            ax.legend(fontsize=7, ncol=5, loc="upper center", bbox_to_anchor=(0.5, -0.32))
            ax.grid(alpha=0.3, axis="y")
        files.append(str(p))
    return files


__all__ = ["CORRECTIONS", "CampaignResult", "best_causal",
           "estimator_configs", "plot_campaign", "print_campaign",
           "run_campaign", "simulated_calibration"]

_ = KGF_N
