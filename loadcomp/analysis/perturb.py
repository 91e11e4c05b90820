"""``loadcomp campaign --perturb``: how far the deviations move when the cell is not the one the
defaults describe.

Each of the simulated cell's dynamic parameters (:data:`PERTURBED`) is moved by ±20 % in turn
(the load cell's filter structure: one section fewer and one more), the cell is **calibrated
again** on its own calibration runs (:func:`loadcomp.analysis.campaign.simulated_calibration`),
and the cases are run; each row gives, per estimator, the worst |mean deviation| over the cases
and its shift from the unperturbed cell — with ``free_air_reference`` also less a free-air run of
each case's motion made on the same perturbed cell, which is how a lab keeps a reference: a new
one whenever the cell changes. This moves the simulator's parameters (the simulator's
side); the calibration still only reads the streams.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from loadcomp.analysis.campaign import run_campaign
from loadcomp.runtime.config import PipelineConfig
from loadcomp.sim import CellParams, cell_params

PERTURBED = ("arm_link_mass_kg", "arm_wrist_mass_kg", "arm_gear_stiffness_n_mm",
             "arm_wrist_stiffness_n_mm", "arm_mode1_damping", "arm_mode2_damping",
             "backlash_mm", "servo_delay_s", "accel_limit_mm_s2", "ft_relax_fraction",
             "ft_relax_time_s", "ft_creep_fraction", "ft_creep_time_s")
"""The cell's dynamic parameters ``--perturb`` moves (besides ``ft_filter_stages``)."""

PERTURB_CASES = ("free-80mm-120cpm", "free-50mm-80cpm", "TA22-50mm-100cpm", "TA22-80mm-120cpm")
"""Cases of a perturbation run (a spread of depth, rate and object; all 15: ``cases``)."""


def perturbations(base: CellParams, names: Sequence[str] = PERTURBED, factor: float = 0.2
                  ) -> list[tuple[str, dict[str, Any]]]:
    """(label, sim overrides) of every perturbation: each parameter × (1 ∓ factor), and the
    filter with one section fewer and one more."""
    out: list[tuple[str, dict[str, Any]]] = [("nominal", {})]
    for n in names:
        v = getattr(base, n)
        for f in (1.0 - factor, 1.0 + factor):
            out.append((f"{n}×{f:g}", {n: type(v)(v * f)}))
    s = base.ft_filter_stages
    for d in (-1, 1):
        if 1 <= s + d <= 4:
            out.append((f"ft_filter_stages={s + d}", {"ft_filter_stages": s + d}))
    return out


def run_perturb(cfg: PipelineConfig, *, cases: Sequence[str] = PERTURB_CASES,
                estimators: Sequence[str] = ("diff", "harmonic", "arm"),
                names: Sequence[str] = PERTURBED, only: Sequence[str] | None = None,
                jobs: int = 2, progress: Callable[[str, int, int], None] | None = None,
                free_air_reference: bool = False) -> list[dict[str, Any]]:
    """One row per perturbation (module docstring); ``only``: just these labels;
    ``free_air_reference``: each case also less a free-air run of its motion, made on the same
    perturbed cell (``worst_ref_kgf``, ``shift_ref_kgf``)."""
    pert = perturbations(cell_params(cfg), names)
    if only is not None:
        pert = [p for p in pert if p[0] in only or p[0] == "nominal"]
    rows: list[dict[str, Any]] = []
    nominal: dict[str, float] = {}
    nominal_ref: dict[str, float] = {}
    for i, (label, over) in enumerate(pert):
        if progress:
            progress(f"perturbation {label}", i, len(pert))
        c = cfg.model_copy(update={"sim": {**cfg.sim, **over}})
        res = run_campaign(c, cases=cases, estimators=estimators, jobs=jobs, ablate=[],
                           corrections=(), free_air_reference=free_air_reference)
        worst = worst_by_estimator(res.rows)
        worst_ref = worst_by_estimator(res.reference_rows)
        if label == "nominal":
            nominal, nominal_ref = dict(worst), dict(worst_ref)
        ident = res.identification
        cal = ident.settings.calibration
        ref: dict[str, Any] = {} if not free_air_reference else {
            "worst_ref_kgf": worst_ref,
            "shift_ref_kgf": _shift(worst_ref, nominal_ref)}
        rows.append({"perturbation": label, "overrides": over, "best": res.best,
                     "worst_kgf": worst,
                     "shift_kgf": _shift(worst, nominal), **ref,
                     "identified": {"filter_stages": ident.filter.stages,
                                    "filter_hz": cal.filter_hz,
                                    "arm_f_hz": ident.arm.f_hz, "arm_zeta": ident.arm.zeta,
                                    "egm_period_s": ident.egm.period_s,
                                    "settle_fraction": cal.settle_fraction,
                                    "settle_time_s": cal.settle_time_s,
                                    "creep_fraction": cal.creep_fraction,
                                    "creep_time_s": cal.creep_time_s},
                     "method": "loadcomp", "sensors": "egm+ft"})
    return rows


def _shift(worst: dict[str, float], nominal: dict[str, float]) -> dict[str, float]:
    """Each estimator's worst case less the unperturbed cell's (kgf; 0 where it has none)."""
    return {k: v - nominal.get(k, v) for k, v in worst.items()}


def worst_by_estimator(rows: Sequence[dict[str, Any]]) -> dict[str, float]:
    """The worst |mean peak deviation| (kgf) of each estimator over campaign ``rows`` (the
    uncompensated ``none`` rows and rows without a deviation left out)."""
    worst: dict[str, float] = {}
    for r in rows:
        if r["estimator"] != "none" and r["mean_dev_kgf"] is not None:
            worst[r["estimator"]] = max(worst.get(r["estimator"], 0.0), abs(r["mean_dev_kgf"]))
    return worst


__all__ = ["PERTURBED", "PERTURB_CASES", "perturbations", "run_perturb", "worst_by_estimator"]
