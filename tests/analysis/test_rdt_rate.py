"""The Net F/T rate comes from the box's own clock: 7 kHz is compensated as well as 1 kHz, and a
configuration that names another rate than the box streams is refused, never compensated."""

from __future__ import annotations

from dataclasses import replace

import pytest

from loadcomp.analysis.simulate import case_session, simulate
from loadcomp.processing.estimation import EstimatorConfig
from loadcomp.processing.peaks import summarize
from loadcomp.processing.settings import NodeSettings
from loadcomp.runtime.config import PipelineConfig
from tests.processing.conftest import calibrated

CFG = PipelineConfig.model_validate({})


def _dev(rate_hz: float, st: NodeSettings) -> tuple[float, list]:
    params = case_session("TA22-50mm-120cpm-40x", 5, CFG).model_copy(
        update={"rdt_rate_hz": rate_hz})
    res = simulate(params, CFG, st).result
    peaks = res.peaks["diff"]
    use = [p for p in peaks if p.counted]
    s = summarize([p.peak_force_n for p in use], [p.reference_force_n for p in use],
                  free_air=False)
    assert s.mean_dev_kgf is not None
    return s.mean_dev_kgf, peaks


def test_7_khz_is_compensated_as_well_as_1_khz() -> None:
    st = calibrated().with_estimators([EstimatorConfig("diff", "diff")])
    d1, _ = _dev(1000.0, st)
    d7, _ = _dev(7000.0, st)
    assert abs(d7 - d1) < 0.02  # kgf


def test_a_box_at_another_rate_than_configured_is_not_compensated() -> None:
    st = calibrated().with_estimators([EstimatorConfig("diff", "diff")])
    pinned = replace(st, calibration=replace(st.calibration, rate_hz=1000.0))
    params = case_session("TA22-50mm-120cpm-8x", 5, CFG).model_copy(
        update={"rdt_rate_hz": 7000.0})
    res = simulate(params, CFG, pinned).result
    assert not res.forces["diff"].tared.any()
    peaks = res.peaks["diff"]
    assert peaks and not any(p.counted for p in peaks)
    assert all("Net F/T settings differ" in p.incomplete_reason for p in peaks)


@pytest.mark.parametrize("rate", [1000.0, 7000.0])
def test_a_box_at_the_configured_rate_is_compensated(rate: float) -> None:
    st = calibrated().with_estimators([EstimatorConfig("diff", "diff")])
    pinned = replace(st, calibration=replace(st.calibration, rate_hz=rate))
    params = case_session("TA22-50mm-120cpm-8x", 5, CFG).model_copy(
        update={"rdt_rate_hz": rate})
    res = simulate(params, CFG, pinned).result
    assert res.forces["diff"].tared.any()
