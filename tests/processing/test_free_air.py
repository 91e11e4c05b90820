"""The free-air reference table: lookup by programmed motion, the correction, its file, and the
peak stage carrying corrected peaks (no simulation)."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from loadcomp.processing.free_air import (
    RAW,
    FreeAirReference,
    MotionReference,
    load_free_air_reference,
    motion_at,
    with_reference_u95,
)
from loadcomp.processing.peak_stage import Annotated, _peak_message
from loadcomp.processing.peaks import KGF_N, Cycle, PeakParams, PeakValues, peak_of_cycle, summarize
from loadcomp.processing.settings import NodeSettings
from loadcomp.runtime.config import PipelineConfig

REF = FreeAirReference("free.mcap sha256:00", (
    MotionReference(50.0, 100.0, 30, {"diff": 2.5, RAW: -40.0}, {"diff": 0.3, RAW: 0.5}),
    MotionReference(80.0, 120.0, 30, {"diff": -1.0, RAW: -90.0}, {"diff": 0.4, RAW: 0.6}),
))


def test_a_peak_is_corrected_by_its_own_motion_only() -> None:
    assert REF.corrected("diff", 50.0, 100.0, 700.0) == pytest.approx(697.5)
    assert REF.corrected("diff", 80.2, 119.8, 700.0) == pytest.approx(701.0)  # RAPID's rounding
    assert REF.corrected(RAW, 50.0, 100.0, 660.0) == pytest.approx(700.0)  # inertia put back
    assert REF.corrected("diff", 65.0, 100.0, 700.0) is None  # a motion the run did not have
    assert REF.corrected("diff", 50.0, 101.0, 700.0) is None
    assert REF.corrected("kf", 50.0, 100.0, 700.0) is None  # an estimator it did not have
    assert REF.streams == {"diff", RAW}


def test_the_programmed_motion_of_a_time_is_the_newest_running_state_before_it() -> None:
    motions = [(1_000, 50.0, 100.0), (9_000, 80.0, 120.0)]
    assert motion_at(motions, 999) is None
    assert motion_at(motions, 1_000) == (50.0, 100.0)
    assert motion_at(motions, 8_999) == (50.0, 100.0)
    assert motion_at(motions, 20_000) == (80.0, 120.0)


def test_the_reference_s_u95_is_combined_into_a_corrected_summary() -> None:
    s = summarize([702.0, 701.0, 703.0], [700.0, 700.0, 700.0], free_air=False,
                  tolerance_kgf=0.4)
    both = with_reference_u95(s, 0.9, 0.4)
    assert s.u95_n is not None and both.u95_n == pytest.approx(math.hypot(s.u95_n, 0.9))
    assert both.mean_dev_n == s.mean_dev_n and both.u95_kgf == pytest.approx(both.u95_n / KGF_N)


def test_the_file_round_trips_and_a_broken_one_is_named(tmp_path: Path) -> None:
    path = tmp_path / "cell1.free-air.yaml"
    REF.dump(path)
    assert load_free_air_reference(path) == REF
    bad = tmp_path / "bad.yaml"
    bad.write_text("motions: [{depth_mm: 50}]\n")
    with pytest.raises(ValueError, match="bad.yaml: not a free-air reference"):
        load_free_air_reference(bad)


def test_the_pipeline_names_the_file_and_the_settings_carry_it(tmp_path: Path) -> None:
    REF.dump(tmp_path / "ref.yaml")
    cfg = PipelineConfig.model_validate({"peaks": {"free_air_reference": "ref.yaml"}})
    st = NodeSettings.from_config(cfg, base_dir=tmp_path)
    assert st.free_air_reference == REF
    assert NodeSettings.from_description(st.describe()) == st  # recordings' node record
    assert NodeSettings.from_config(PipelineConfig.model_validate({})).free_air_reference is None


def test_a_peak_message_carries_its_corrected_forces_when_the_motion_is_known() -> None:
    c = Cycle(0, 0.0, 1, -50.0, 2, 0.0)
    v = PeakValues(1, 660.0, 702.0, 50.0, 700.0, False)
    a = Annotated(c, 1, 0, 1, True, 50.0, 100.0)
    m = _peak_message("diff", True, a, v, 0, 0, 0, REF)
    assert m.free_air_corrected_force_n == pytest.approx(699.5)
    assert m.free_air_corrected_raw_force_n == pytest.approx(700.0)
    other = _peak_message("diff", True, Annotated(c, 1, 0, 1, True, 65.0, 100.0), v, 0, 0, 0,
                          REF)
    assert not other.HasField("free_air_corrected_force_n")
    assert not other.HasField("free_air_corrected_raw_force_n")
    plain = _peak_message("diff", True, a, v, 0, 0, 0, None)
    assert not plain.HasField("free_air_corrected_force_n")


def test_a_run_declared_in_free_air_has_a_0_n_reference_without_truth() -> None:
    """The real cell has no truth: ``free_air_run`` makes its free-air run's peaks the forces at
    the bottom against 0 N (what a reference table is made of); undeclared, they have none."""
    t = np.arange(0, 600_000_000, 1_000_000, dtype=np.int64)
    z = -25.0 * (1.0 - np.cos(2 * np.pi * t / 600e6))  # one compression, bottom at 300 ms
    f = 3.0 + 0.0 * z  # an inertial residue, N
    c = Cycle(0, 0.0, 300_000_000, -50.0, 599_000_000, 0.0)
    args = (c, None, t, f, f + 0.5, t, z, None, None)
    v = peak_of_cycle(args[0], replace(PeakParams(), free_air_run=True), *args[1:])
    assert v is not None and v.free_air and v.reference_n == 0.0
    assert v.peak_n == pytest.approx(3.5) and v.raw_peak_n == pytest.approx(3.0)
    plain = peak_of_cycle(args[0], PeakParams(), *args[1:])
    assert plain is not None and not plain.free_air and plain.reference_n is None


def test_a_table_for_some_estimators_keeps_the_uncompensated_force() -> None:
    few = REF.only({"kf"})
    assert few.streams == {RAW} and few.source == REF.source
    assert few.corrected("diff", 50.0, 100.0, 700.0) is None
    assert REF.only({"diff"}) == REF
