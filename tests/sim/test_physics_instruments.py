"""The lab's reference instruments: the interferometer's two heads and the accelerometer."""

from __future__ import annotations

import math

import numpy as np
import pytest

from loadcomp.sim import G_M_S2, CellModel, CellParams, case_params

from .conftest import quiet


def test_the_two_heads_cancel_the_tilt_and_read_the_true_depth() -> None:
    p = case_params("TA22-50mm-100cpm-10x", quiet(itf_misalign_b_deg=0.0, itf_scale_a_ppm=0.0,
                                                  itf_scale_b_ppm=0.0))
    m = CellModel(p)
    d = m.ref_depth_arrays(12.0)
    s = m.sample(d.t_s)
    down = s.z_tool[0] - s.z_tool
    np.testing.assert_allclose(d.displacement_mm, down, atol=1e-12)
    tilt = np.abs(d.head_a_mm - d.head_b_mm).max()
    assert tilt > 0.02  # mm: the bending arm tilts the tool; the mean does not see it


def test_a_misaligned_head_reads_the_cosine() -> None:
    p = case_params("TA22-50mm-100cpm-10x", quiet(itf_tilt_rad_per_mm=0.0,
                                                  itf_misalign_b_deg=2.0))
    d = CellModel(p).ref_depth_arrays(12.0)
    big = np.abs(d.head_a_mm) > 10
    ratio = d.head_b_mm[big] / d.head_a_mm[big]
    np.testing.assert_allclose(ratio, math.cos(math.radians(2.0)) * (1 - 0.6e-6)
                               / (1 + 0.8e-6), rtol=1e-9)


def test_interferometer_and_accelerometer_clocks() -> None:
    p = CellParams(itf_clock_ppm=100.0, acc_clock_ppm=-200.0)
    m = CellModel(p)
    d = m.ref_depth_arrays(2.0)
    np.testing.assert_allclose(np.diff(d.t_s), 1e-3 / (1 + 100e-6), rtol=1e-9)
    np.testing.assert_allclose(np.diff(d.t_dev_s), 1e-3, rtol=1e-9)
    a = m.ref_accel_arrays(2.0)
    assert np.all(np.diff(a.timestamp_ms) == p.acc_interval_ms)  # ≤ 100 Hz, its ms stamps
    np.testing.assert_allclose(np.diff(a.t_s), 0.010 / (1 - 200e-6), rtol=1e-9)


def test_accelerometer_reads_gravity_at_rest_and_the_tool_in_motion() -> None:
    p = case_params("free-80mm-100cpm-10x", quiet(acc_tilt_deg=0.0))
    m = CellModel(p)
    a = m.ref_accel_arrays()
    rest = a.t_s < 2.5
    np.testing.assert_allclose(a.accel_g[rest, 2], 1.0, atol=1e-9)
    s = m.sample(a.t_s)
    moving = (a.t_s > 8) & (a.t_s < 12)
    meas = (a.accel_g[moving, 2] - 1.0) * G_M_S2 * 1000.0
    # its 40 Hz low-pass lags a little behind the tool; the correlation is near 1
    assert np.corrcoef(meas, s.a_tool[moving])[0, 1] > 0.95


def test_accelerometer_range_resolution_and_noise() -> None:
    p = CellParams(acc_range_g=1.2, test_object="free")
    m = CellModel(case_params("free-80mm-120cpm-10x", p))
    g = m.ref_accel_arrays().accel_g[:, 2]
    assert g.max() == pytest.approx(1.2, abs=p.acc_resolution_g)  # clipped at its range
    q = g / p.acc_resolution_g
    np.testing.assert_allclose(q, np.rint(q), atol=1e-6)
    rest = CellModel(CellParams()).ref_accel_arrays(2.5).accel_g[:, 2]
    assert np.std(rest) == pytest.approx(CellParams().acc_noise_g, rel=0.2)


def test_reference_streams_equal_the_arrays(ta22_model: CellModel) -> None:
    for kind in ("depth", "accel"):
        st = ta22_model.ref_stream(kind)
        if kind == "depth":
            arr = ta22_model.ref_depth_arrays(5.0)
            got = [st.next() for _ in range(len(arr))]
            assert np.array_equal([g[2][0] for g in got], arr.displacement_mm)
            assert np.array_equal([g[1] for g in got], arr.t_dev_s)
        else:
            acc = ta22_model.ref_accel_arrays(50.0)
            got = [st.next() for _ in range(len(acc))]
            assert np.array_equal(np.array([g[2] for g in got]), acc.accel_g)
            assert np.array_equal([g[1] for g in got], acc.timestamp_ms / 1000.0)


def test_the_accelerometer_computed_ahead_gives_the_same_readings(ta22_model: CellModel) -> None:
    ahead = ta22_model.ref_stream("accel", prefetch=True)  # accel_ingest's: blocks on a thread
    try:
        acc = ta22_model.ref_accel_arrays(25.0)  # three blocks: the first and two computed ahead
        got = [ahead.next() for _ in range(len(acc))]
    finally:
        ahead.close()
    assert np.array_equal(np.array([g[2] for g in got]), acc.accel_g)
    assert np.array_equal([g[1] for g in got], acc.timestamp_ms / 1000.0)
