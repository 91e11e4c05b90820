"""Everything the node computes with, from ``pipeline.yaml`` or a recording's metadata."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from loadcomp.processing.compliance import Compliance
from loadcomp.processing.estimation import EstimatorBank, EstimatorConfig
from loadcomp.processing.free_air import FreeAirReference, load_free_air_reference
from loadcomp.processing.loadcell import LoadCellCalibration
from loadcomp.processing.peaks import PeakParams
from loadcomp.processing.tare import TareKeeper, TareSettings
from loadcomp.processing.timeline import TimelineSpec
from loadcomp.runtime.calibration_file import CalibrationFile
from loadcomp.runtime.config import PipelineConfig

TARE_MODES = ("before-start", "contact-dwell")
"""``before-start``: a free-air window before the running flag (ours); ``contact-dwell``: the
study's tare, at rest at the contact zero point before the first compression (preload on)."""


@dataclass(frozen=True)
class NodeSettings:
    """The node's settings (:mod:`loadcomp.processing.node`); units in the names, times ns."""

    ts_s: float = 0.004
    estimators: tuple[EstimatorConfig, ...] = (EstimatorConfig("diff", "diff"),)
    align_clocks: bool = True
    clock_block_s: float = 1.0
    clock_window_blocks: int = 30
    delay_matching: bool = True
    bound_ns: int = 200_000_000
    calibration: LoadCellCalibration = LoadCellCalibration()
    compliance: Compliance | None = None
    tare: TareSettings = TareSettings()
    peaks: PeakParams = PeakParams()
    match_filter_hz: float | None = None  # ablation: low-pass a_est like the load cell instead
    # of inverting the load cell's filter ("compensate like with like"); None: off
    tare_mode: str = "before-start"
    calibration_source: str | None = None  # "path sha256:…" of the calibration file used
    accel_axis: tuple[float, float, float] = (0.0, 0.0, 1.0)  # the tool accelerometer's axis
    # (unit vector in its frame, up; identified by the calibration), the side input's direction
    free_air_reference: FreeAirReference | None = None  # peaks less a free-air run's errors

    def __post_init__(self) -> None:
        if self.tare_mode not in TARE_MODES:
            raise ValueError(f"tare_mode {self.tare_mode!r}: expected one of {TARE_MODES}")

    @property
    def egm_spec(self) -> TimelineSpec:
        return TimelineSpec.egm(self.ts_s, align=self.align_clocks, block_s=self.clock_block_s,
                                window_blocks=self.clock_window_blocks)

    @property
    def ft_spec(self) -> TimelineSpec:
        return TimelineSpec.netft(align=self.align_clocks, block_s=self.clock_block_s,
                                  window_blocks=self.clock_window_blocks)

    @classmethod
    def from_config(cls, cfg: PipelineConfig, *,
                    estimators: Sequence[EstimatorConfig] | None = None,
                    base_dir: Path | None = None) -> NodeSettings:
        """Settings from the pipeline config (``calibration_csv`` relative to ``base_dir``)."""
        c, pk = cfg.compensator, cfg.peaks
        gain = c.gain
        compliance: Compliance | None = None
        if c.compliance_table:
            compliance = Compliance.from_table(c.compliance_table)
        elif c.compliance_mm_per_kgf > 0:
            compliance = Compliance.linear(c.compliance_mm_per_kgf)
        if c.calibration_csv is not None:
            from loadcomp.processing.static_data import load_static_csv
            from loadcomp.processing.static_test import spring_rate

            path = c.calibration_csv
            if not path.is_absolute() and base_dir is not None:
                path = base_dir / path
            res = spring_rate(load_static_csv(path))
            gain = res.loadcell_gain
            if compliance is None:
                compliance = Compliance.linear(res.compliance_mm_per_kgf)
        ests = tuple(estimators) if estimators is not None else tuple(
            EstimatorConfig.from_spec(s) for s in cfg.estimator.estimators)
        st = cls(
            ts_s=cfg.estimator.ts_s,
            estimators=ests,
            align_clocks=c.align_clocks,
            clock_block_s=c.clock_block_s,
            clock_window_blocks=c.clock_window_blocks,
            delay_matching=c.delay_matching,
            bound_ns=round(c.bound_ms * 1e6),
            calibration=LoadCellCalibration(gain, c.offset_n, c.loadcell_filter_hz,
                                            c.loadcell_rate_hz, c.loadcell_filter_stages,
                                            c.loadcell_regularise_hz),
            compliance=compliance,
            tare=TareSettings(
                window_ns=round(c.tare_window_s * 1e9), margin_ns=round(c.tare_margin_s * 1e9),
                apply_after_ns=round(c.state_wait_ms * 1e6), max_std_n=c.tare_max_std_n,
                max_motion_mm=c.tare_max_motion_mm, g_m_s2=c.g_m_s2,
                expected_mass_kg=c.tool_mass_expected_kg,
                mass_tolerance_kg=c.tool_mass_tolerance_kg),
            peaks=PeakParams(
                hysteresis_mm=pk.hysteresis_mm, close_after_ns=round(pk.close_after_s * 1e9),
                fit_half_ns=round(pk.fit_half_window_s * 1e9), count_last=pk.count_last,
                skip_first=pk.skip_first, free_air_threshold_n=pk.free_air_threshold_n,
                spring_rate_n_mm=pk.spring_rate_n_mm, preload_n=pk.preload_n,
                free_air_run=pk.free_air_run),
        )
        if c.calibration is not None:
            path = c.calibration
            if not path.is_absolute() and base_dir is not None:
                path = base_dir / path
            st = st.with_calibration_file(path)
        if pk.free_air_reference is not None:
            path = pk.free_air_reference
            if not path.is_absolute() and base_dir is not None:
                path = base_dir / path
            st = replace(st, free_air_reference=load_free_air_reference(path))
        return st

    def with_calibration_file(self, path: Path) -> NodeSettings:
        """These settings with what the cell's calibration file at ``path`` measured
        (:meth:`with_calibration`)."""
        from loadcomp.runtime.calibration_file import file_sha256, load_calibration

        return self.with_calibration(load_calibration(path),
                                     f"{path} sha256:{file_sha256(path)}")

    def with_calibration(self, f: CalibrationFile, source: str) -> NodeSettings:
        """These settings with what a calibration file measured (EGM period, load-cell gain,
        filter, settling and creep, compliance, expected tool mass, the ``arm`` mode, the
        accelerometer's axis, delays of estimators that have none); ``source``: where it came
        from (recorded in the metadata)."""
        lc = f.loadcell
        tare = self.tare if self.tare.expected_mass_kg is not None else replace(
            self.tare, expected_mass_kg=f.tool_mass_kg)
        axis = self.accel_axis if f.accelerometer is None else f.accelerometer.axis
        return replace(
            self.with_estimator_calibration(f), ts_s=f.egm_period_s,
            calibration=replace(self.calibration, gain=lc.gain, offset_n=lc.offset_n,
                                filter_hz=lc.filter_hz, filter_stages=lc.filter_stages,
                                regularise_hz=lc.regularise_hz,
                                settle_fraction=0.0 if lc.settling is None else
                                lc.settling.fraction,
                                settle_time_s=None if lc.settling is None else
                                lc.settling.time_s,
                                creep_fraction=0.0 if lc.creep is None else lc.creep.fraction,
                                creep_time_s=None if lc.creep is None else lc.creep.time_s),
            compliance=Compliance.from_table(f.compliance_table), tare=tare,
            calibration_source=source, accel_axis=axis)

    def with_estimator_calibration(self, f: CalibrationFile) -> NodeSettings:
        """These settings' estimators with what a calibration file measured for them: the
        ``arm`` mode (where its params do not give it) and the delays of estimators that have
        none (the rest of :meth:`with_calibration`, for estimators chosen after it)."""
        ests = []
        for e in self.estimators:
            if e.name == "arm":
                given = dict(e.params)
                e = replace(e, params=tuple(sorted({"f_hz": f.arm.f_hz, "zeta": f.arm.zeta,
                                                    **given}.items())))
            if e.delay_samples is None and e.label in f.delays_samples:
                e = replace(e, delay_samples=f.delays_samples[e.label])
            ests.append(e)
        return replace(self, estimators=tuple(ests))

    def with_estimators(self, estimators: Sequence[EstimatorConfig]) -> NodeSettings:
        return replace(self, estimators=tuple(estimators))

    def bank(self, *, live: bool) -> EstimatorBank:
        return EstimatorBank.build(self.estimators, self.ts_s, live=live,
                                   delay_matching=self.delay_matching)

    def tare_keeper(self) -> TareKeeper:
        """A fresh tare of these settings (each stage of the node keeps its own)."""
        return TareKeeper(self.tare, mode=self.tare_mode,
                          cycles=(self.peaks.hysteresis_mm, self.peaks.close_after_ns))

    def describe(self) -> dict[str, Any]:
        """JSON-able description (stored in recordings' metadata)."""
        cal, tr, pk = self.calibration, self.tare, self.peaks
        comp = None if self.compliance is None else [list(p) for p in self.compliance.table()]
        return {
            "ts_s": self.ts_s, "estimators": [e.describe() for e in self.estimators],
            "align_clocks": self.align_clocks, "clock_block_s": self.clock_block_s,
            "clock_window_blocks": self.clock_window_blocks,
            "delay_matching": self.delay_matching, "bound_ns": self.bound_ns,
            "calibration": {"gain": cal.gain, "offset_n": cal.offset_n,
                            "filter_hz": cal.filter_hz, "rate_hz": cal.rate_hz,
                            "filter_stages": cal.filter_stages,
                            "regularise_hz": cal.regularise_hz,
                            "settle_fraction": cal.settle_fraction,
                            "settle_time_s": cal.settle_time_s,
                            "creep_fraction": cal.creep_fraction,
                            "creep_time_s": cal.creep_time_s},
            "compliance_table": comp,
            "tare": {"window_ns": tr.window_ns, "margin_ns": tr.margin_ns,
                     "apply_after_ns": tr.apply_after_ns, "max_std_n": tr.max_std_n,
                     "max_motion_mm": tr.max_motion_mm, "g_m_s2": tr.g_m_s2,
                     "expected_mass_kg": tr.expected_mass_kg,
                     "mass_tolerance_kg": tr.mass_tolerance_kg},
            "peaks": {"hysteresis_mm": pk.hysteresis_mm, "close_after_ns": pk.close_after_ns,
                      "fit_half_ns": pk.fit_half_ns, "count_last": pk.count_last,
                      "skip_first": pk.skip_first,
                      "free_air_threshold_n": pk.free_air_threshold_n,
                      "spring_rate_n_mm": pk.spring_rate_n_mm, "preload_n": pk.preload_n,
                      "free_air_run": pk.free_air_run},
            "match_filter_hz": self.match_filter_hz, "tare_mode": self.tare_mode,
            "calibration_source": self.calibration_source,
            "accel_axis": list(self.accel_axis),
            "free_air_reference": (None if self.free_air_reference is None
                                   else self.free_air_reference.describe()),
        }

    @classmethod
    def from_description(cls, d: dict[str, Any]) -> NodeSettings:
        """Inverse of :meth:`describe`."""
        cal, tr, pk = d["calibration"], d["tare"], d["peaks"]
        comp = d.get("compliance_table")
        return cls(
            ts_s=float(d["ts_s"]),
            estimators=tuple(EstimatorConfig(e["label"], e["name"],
                                             tuple(sorted(e["params"].items())),
                                             e["delay_samples"]) for e in d["estimators"]),
            align_clocks=bool(d["align_clocks"]), clock_block_s=float(d["clock_block_s"]),
            clock_window_blocks=int(d["clock_window_blocks"]),
            delay_matching=bool(d["delay_matching"]), bound_ns=int(d["bound_ns"]),
            calibration=LoadCellCalibration(cal["gain"], cal["offset_n"], cal["filter_hz"],
                                            cal["rate_hz"], int(cal.get("filter_stages", 1)),
                                            cal.get("regularise_hz"),
                                            float(cal.get("settle_fraction", 0.0)),
                                            cal.get("settle_time_s"),
                                            float(cal.get("creep_fraction", 0.0)),
                                            cal.get("creep_time_s")),
            compliance=None if comp is None else Compliance(tuple(float(p[0]) for p in comp),
                                                            tuple(float(p[1]) for p in comp)),
            tare=TareSettings(**tr),
            peaks=PeakParams(**pk),
            match_filter_hz=d.get("match_filter_hz"),
            tare_mode=str(d.get("tare_mode", "before-start")),
            calibration_source=d.get("calibration_source"),
            accel_axis=_axis(d.get("accel_axis", (0.0, 0.0, 1.0))),
            free_air_reference=(None if d.get("free_air_reference") is None
                                else FreeAirReference.from_description(d["free_air_reference"])),
        )


def _axis(v: Sequence[float]) -> tuple[float, float, float]:
    x, y, z = (float(c) for c in v)
    return x, y, z


__all__ = ["TARE_MODES", "NodeSettings"]
