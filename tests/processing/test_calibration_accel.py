"""The accelerometer's axis, bias and delay identified against the load cell in free air."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from loadcomp.calibration.accel import identify_accel
from loadcomp.calibration.delay import fit_delays
from loadcomp.processing.estimators import make_estimator
from loadcomp.processing.offline import NodeInputs, run_node
from tests.processing.conftest import calibrated, estimators, session


def test_free_air_run_gives_axis_bias_delay_with_uncertainty() -> None:
    sess = session("free-80mm-120cpm-20x", seed=1000)
    st = calibrated()
    cal = identify_accel(sess.inputs, st, g_m_s2=9.81, source="free-80mm-120cpm-20x")
    p = sess.params  # the simulator's truth, read by the test only
    assert cal.tilt_deg == pytest.approx(p.acc_tilt_deg, abs=max(0.05, 3 * cal.u_tilt_deg))
    assert cal.u_tilt_deg < 0.05
    # the sensor has no bias of its own here: what is left is standard vs local gravity
    assert cal.bias_mm_s2 == pytest.approx(9806.65 - 9810.0, abs=3 * cal.u_bias_mm_s2 + 0.5)
    assert abs(cal.delay_ms) < 15.0 and cal.u_delay_ms < 1.0
    # the same lag seen through the fusion: its fitted matching delay = the readings' mean age
    # (its lag_ms) + the accelerometer's delay behind the force
    res = run_node(sess.inputs, replace(st, delay_matching=False).with_estimators(
        estimators("accel_kf")))
    fit = fit_delays(res, sess.inputs.pose.z_mm)[0]
    lag_ms = make_estimator("accel_kf").delay_samples * st.ts_s * 1e3
    assert fit.delay_s * 1e3 == pytest.approx(lag_ms + cal.delay_ms, abs=1.0)
    tare = next(t for t in res.tares if t.ok)
    assert cal.provenance["mass_kg"] == pytest.approx(tare.m_tool_kg, rel=0.03)
    assert cal.residual_mm_s2 < 0.2 * 4 * math.pi ** 2 * 2.0 ** 2 * 40.0  # vs the motion's a
    assert cal.provenance["recording"] == "free-80mm-120cpm-20x"


def test_no_accelerometer_is_a_clear_error() -> None:
    sess = session("free-50mm-120cpm-12x")
    bare = NodeInputs(sess.inputs.pose, sess.inputs.wrench, sess.inputs.states)
    with pytest.raises(ValueError, match="no accelerometer readings"):
        identify_accel(bare, calibrated())
