"""The cell's calibration from its measurements → :class:`~loadcomp.runtime.calibration_file.
CalibrationFile` (what ``loadcomp calibrate`` writes).

Inputs, all things a user of the real cell has: the static test's evaluation (gain, deflection
table; :func:`loadcomp.processing.static_test.spring_rate`), the calibration procedure's
free-air recording (:func:`loadcomp.calibration.cell.identify_free_air`: EGM period, the load
cell's low-pass, tool mass, arm mode), a single-rate free-air recording for the estimators'
matching delays (:func:`loadcomp.calibration.delay.fit_delays`; the calibration recording itself
when none is given — then estimators fitted to one rate, like ``harmonic``, get a poor delay)
and the procedure's spring step (:func:`loadcomp.calibration.settling.identify_settling`: the
load cell's settling and, on a long enough hold, its creep, inverted from then on — in the
free-air identification and the delay fit too; without a step the file has neither and none is
inverted). When the free-air recording has the tool accelerometer (``ref/accel``), its axis is
identified from the stationary stretch (:func:`loadcomp.calibration.accel.identify_accel`;
tilt, bias and lag in the provenance) and the node projects its readings on that axis from then
on. Last, the free-air recording is replayed through every estimator with the fitted delays,
and their free-air peaks rank them (:mod:`loadcomp.calibration.ranking`;
``provenance.estimators.deploy``: the one to deploy per sensor set).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

from loadcomp.calibration.accel import AccelCalibration, identify_accel
from loadcomp.calibration.cell import CellIdentification, identify_free_air
from loadcomp.calibration.delay import fit_delays
from loadcomp.calibration.ranking import describe as describe_scores
from loadcomp.calibration.ranking import score_free_air
from loadcomp.calibration.settling import SettlingFit, identify_settling
from loadcomp.processing.compliance import Compliance
from loadcomp.processing.estimation import EstimatorConfig
from loadcomp.processing.offline import NodeInputs, run_node
from loadcomp.processing.settings import NodeSettings
from loadcomp.runtime.calibration_file import (
    AccelerometerSection,
    ArmSection,
    CalibrationFile,
    LoadCellSection,
    SettlingSection,
)
from loadcomp.runtime.config import PipelineConfig


def uncalibrated(cfg: PipelineConfig) -> PipelineConfig:
    """``cfg`` without its calibration file (what a calibration starts from)."""
    comp = cfg.compensator.model_copy(update={"calibration": None})
    return cfg.model_copy(update={"compensator": comp})


def reported_filter_hz(inp: NodeInputs, configured_hz: float | None) -> float:
    """The low-pass the box announced on ``ft/config`` (else the configured one, else 8 Hz)."""
    for b in inp.boxes:
        if b.filter_index and b.filter_cutoff_hz > 0:
            return float(b.filter_cutoff_hz)
    return configured_hz or 8.0


def accelerometer_axis(free_air: NodeInputs, st: NodeSettings, source: str = ""
                       ) -> tuple[AccelerometerSection | None, dict[str, Any] | str]:
    """The accelerometer's section and its provenance (the identification), or None and why
    not, from the free-air recording (named ``source``)."""
    if not free_air.has_accel:
        return None, "no accelerometer in the calibration run: its z axis is used"
    try:
        acc: AccelCalibration = identify_accel(free_air, st, source=source)
    except ValueError as e:
        return None, f"not identified ({e}): its z axis is used"
    x, y, z = (round(v, 7) for v in acc.axis)
    return AccelerometerSection(axis=(x, y, z)), acc.describe()


def calibrate_cell(base: NodeSettings, gain: float, u_gain: float,
                   compliance: Sequence[tuple[float, float]], free_air: NodeInputs,
                   estimators: Sequence[EstimatorConfig], *, delay_run: NodeInputs | None = None,
                   configured_filter_hz: float | None = 8.0, cell: str = "cell1",
                   sources: dict[str, Any] | None = None, step: NodeInputs | None = None,
                   rank: bool = True) -> tuple[CalibrationFile, CellIdentification]:
    """The calibration file's content (module docstring) and the identification behind it.
    ``estimators``: those whose delays to fit and to rank (``arm`` gets the identified mode);
    ``step``: the spring step's recording (the settling); ``rank`` False: no ranking (a
    campaign ranks on its own cases)."""
    settling: SettlingFit | None = identify_settling(step) if step is not None else None
    st0 = replace(base, calibration=replace(
        base.calibration, gain=gain,
        settle_fraction=0.0 if settling is None else round(settling.fraction, 7),
        settle_time_s=None if settling is None else round(settling.time_s, 5),
        creep_fraction=0.0 if settling is None or settling.creep_fraction is None
        else round(settling.creep_fraction, 7),
        creep_time_s=None if settling is None or settling.creep_time_s is None
        else round(settling.creep_time_s, 3)),
                  compliance=Compliance.from_table(compliance))
    ident = identify_free_air(free_air, st0,
                              reported_filter_hz=reported_filter_hz(free_air,
                                                                    configured_filter_hz))
    arm = ident.arm_config().params
    ests = [replace(e, params=arm) if e.name == "arm" and not e.params else e
            for e in estimators]
    run = delay_run if delay_run is not None else free_air
    res = run_node(run, replace(ident.settings, delay_matching=False).with_estimators(ests))
    delays = {f.estimator: round(float(f.delay_samples), 4) for f in fit_delays(res,
                                                                                 run.pose.z_mm)}
    cal = ident.settings.calibration
    free_air_name = str((sources or {}).get("free_air", ""))
    accel, accel_prov = accelerometer_axis(free_air, ident.settings, free_air_name)
    if accel is not None:  # the identification's settings as the file gives them
        ident = replace(ident, settings=replace(ident.settings, accel_axis=accel.axis))
    tuned = [replace(e, delay_samples=delays.get(e.label)) for e in ests]
    scores = (score_free_air(run_node(free_air, ident.settings.with_estimators(tuned)))
              if rank else None)
    prov: dict[str, Any] = dict(sources or {})
    prov["static_test"] = {"gain": gain, "u_gain": u_gain, "loads": len(compliance)}
    prov["identification"] = ident.describe()
    prov["identification"]["settling"] = (
        "not identified (no spring step given): not inverted" if settling is None
        else settling.describe())
    prov["identification"]["accelerometer"] = accel_prov
    prov["delays"] = "fit_delays on the " + ("delay run" if delay_run is not None else
                                             "calibration run") + " (zero delays, tared)"
    if scores is not None:
        prov["estimators"] = describe_scores(scores, free_air_name)
    out = CalibrationFile(
        cell=cell, egm_period_s=round(ident.egm.period_s, 12),
        loadcell=LoadCellSection(gain=gain, offset_n=cal.offset_n, filter_hz=cal.filter_hz,
                                 filter_stages=cal.filter_stages,
                                 regularise_hz=cal.regularise_hz,
                                 settling=None if cal.settle_time_s is None else
                                 SettlingSection(fraction=cal.settle_fraction,
                                                 time_s=cal.settle_time_s),
                                 creep=None if cal.creep_time_s is None else
                                 SettlingSection(fraction=cal.creep_fraction,
                                                 time_s=cal.creep_time_s)),
        compliance_table=[(float(f), float(d)) for f, d in compliance],
        tool_mass_kg=round(ident.tool_mass_kg, 5),
        arm=ArmSection(f_hz=round(ident.arm.f_hz, 5), zeta=round(ident.arm.zeta, 5)),
        accelerometer=accel, delays_samples=delays, provenance=prov)
    return out, ident


__all__ = ["accelerometer_axis", "calibrate_cell", "reported_filter_hz", "uncalibrated"]
