"""The cell identified from one free-air calibration recording (what a user of the real cell has).

:func:`identify_free_air` takes a free-air run's streams (poses, wrenches, the test states) and
the node settings so far (the static calibration: gain, compliance) and identifies, in order:

1. the EGM period on the host clock (:func:`~loadcomp.calibration.identify.stream_period`; the
   estimators' ``ts_s`` and the EGM timeline's cycle), and the box's tick rate;
2. the load cell's low-pass from the run's longest stationary stretch (the procedure's 20 s
   hold; the box's reported ``setuserfilter`` cutoff is the start of the search, not the answer;
   :func:`~loadcomp.calibration.identify.loadcell_filter`), inverted from then on with the
   regularisation ``regularise_hz`` when it has more than one section;
3. the tool mass (the tare of the run, with those settings);
4. the arm's dominant mode (:func:`~loadcomp.calibration.identify.fit_arm_mode`), from the poses
   and the tared free-air force within ``bottom_window_ns`` of each compression's bottom (where
   the peaks are taken).

The matching delays of the estimators are identified afterwards on the same run, with these
settings (:func:`loadcomp.calibration.delay.fit_delays`), by the caller.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from loadcomp.calibration.identify import (
    ArmFit,
    FilterFit,
    PeriodFit,
    fit_arm_mode,
    loadcell_filter,
    stationary_stretch,
    stream_period,
)
from loadcomp.processing.estimation import EstimatorConfig
from loadcomp.processing.loadcell import FT_CLOCK_HZ
from loadcomp.processing.offline import NodeInputs, run_node
from loadcomp.processing.peaks import detect_cycles
from loadcomp.processing.settings import NodeSettings

REGULARISE_HZ = 100.0
"""Cutoff of the first-order section after each inverted load-cell section (a design choice:
flat to 0.02 % at the compressions' 2 Hz, noise gain ≈ 100/f_section per section)."""


@dataclass(frozen=True)
class CellIdentification:
    """What :func:`identify_free_air` found, each with its fit's figures."""

    egm: PeriodFit
    ft_tick: PeriodFit
    stationary_s: float
    filter: FilterFit
    tool_mass_kg: float
    arm: ArmFit
    settings: NodeSettings  # the input settings with the identified clocks and filter

    def arm_config(self, label: str = "arm") -> EstimatorConfig:
        """The ``arm`` estimator with the identified mode."""
        return EstimatorConfig(label, "arm", (("f_hz", self.arm.f_hz), ("zeta", self.arm.zeta)))

    def describe(self) -> dict[str, Any]:
        """JSON-able summary (figures, uncertainties, residuals)."""
        f, a = self.filter, self.arm
        return {
            "egm_period_s": self.egm.period_s, "u_egm_period_s": self.egm.u_period_s,
            "ft_tick_hz": 1.0 / self.ft_tick.period_s,
            "u_ft_tick_hz": self.ft_tick.u_period_s / self.ft_tick.period_s ** 2,
            "stationary_s": self.stationary_s,
            "filter": {"stages": f.stages, "cutoff_hz": f.cutoff_hz, "u_cutoff_hz": f.u_cutoff_hz,
                       "residual_db": f.residual_db, "other_stages_residual_db": f.second_db,
                       "reported_hz": f.reported_hz, "samples": f.samples},
            "tool_mass_kg": self.tool_mass_kg,
            "arm": {"f_hz": a.f_hz, "zeta": a.zeta, "delay_s": a.delay_s, "rms_n": a.rms_n,
                    "rms_rigid_n": a.rms_rigid_n, "samples": a.samples},
        }


def identify_free_air(inp: NodeInputs, base: NodeSettings, *, reported_filter_hz: float,
                      regularise_hz: float = REGULARISE_HZ,
                      bottom_window_ns: int = 100_000_000) -> CellIdentification:
    """Identify the cell from a free-air run (module docstring)."""
    p, w = inp.pose, inp.wrench
    egm = stream_period(p.seq, p.recv_time_ns)
    tick = stream_period(w.ft_sequence, w.recv_time_ns)
    a, b = stationary_stretch(p.recv_time_ns, p.z_mm)
    sel = (w.recv_time_ns >= a) & (w.recv_time_ns <= b)
    rate = FT_CLOCK_HZ / float(np.median(np.diff(w.ft_sequence)))
    filt = loadcell_filter(w.force_n[sel], rate, reported_filter_hz)
    st = replace(base, ts_s=egm.period_s, calibration=replace(
        base.calibration, filter_hz=filt.cutoff_hz, filter_stages=filt.stages,
        regularise_hz=regularise_hz if filt.stages > 1 else None))
    res = run_node(inp, replace(st, delay_matching=False).with_estimators(
        [EstimatorConfig("diff", "diff")]))
    tare = next((t for t in res.tares if t.ok), None)
    cycles = detect_cycles(res.pose_time_ns, p.z_mm, st.peaks.hysteresis_mm,
                           st.peaks.close_after_ns)
    if tare is None or not cycles:
        raise ValueError("the free-air run has no tare or no compressions to identify from")
    fc, e = res.forces["diff"], res.estimates["diff"]
    bottoms = np.array([c.t_bottom for c in cycles], dtype=np.int64)
    k = np.clip(np.searchsorted(bottoms, fc.time_ns), 1, len(bottoms) - 1)
    near = np.minimum(np.abs(fc.time_ns - bottoms[k - 1]), np.abs(fc.time_ns - bottoms[k]))
    use = (near <= bottom_window_ns) & fc.tared
    arm = fit_arm_mode(e.time_ns, e.z_corr_mm, fc.time_ns[use], fc.fz_mes_n[use], tare.m_tool_kg,
                       st.ts_s)
    return CellIdentification(egm, tick, (b - a) * 1e-9, filt, tare.m_tool_kg, arm, st)


__all__ = ["REGULARISE_HZ", "CellIdentification", "identify_free_air"]
