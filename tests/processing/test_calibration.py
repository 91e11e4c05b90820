"""Load-cell filter inversion, static calibration, compliance: streaming == batch, and right."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lfilter

from loadcomp.processing.compensation import (
    Compliance,
    Defilter,
    LoadCellCalibration,
    calibrate,
    calibrate_batch,
    defilter_batch,
    interp_batch,
    interp_scalar,
)


def test_defilter_inverts_a_first_order_low_pass_exactly() -> None:
    alpha = LoadCellCalibration(filter_hz=8.0).alpha  # the model the compensator assumes
    assert alpha is not None
    rng = np.random.default_rng(0)
    x = 500 * np.sin(np.arange(4000) * 0.0126) ** 2 + rng.normal(0, 0.15, 4000)
    y = lfilter([alpha], [1.0, alpha - 1.0], x, zi=[(1.0 - alpha) * x[0]])[0]
    gap = np.zeros(4000, dtype=np.int64)
    back = defilter_batch(y, gap, alpha)
    assert np.max(np.abs(back[1:] - x[1:])) < 1e-9
    d = Defilter(alpha)
    stream = np.array([d.step(float(v), 0) for v in y])
    assert np.array_equal(stream, back)


def test_defilter_after_a_gap_assumes_a_held_input() -> None:
    alpha = 0.05
    x = np.full(50, 10.0)
    x[20:] = 30.0
    y = lfilter([alpha], [1.0, alpha - 1.0], x, zi=[(1.0 - alpha) * x[0]])[0]
    keep = np.r_[0:25, 28:50]  # samples 25..27 lost
    gap = np.zeros(len(keep), dtype=np.int64)
    gap[25] = 3
    back = defilter_batch(y[keep], gap, alpha)
    assert back[25] == pytest.approx(30.0)
    d = Defilter(alpha)
    assert np.array_equal(np.array([d.step(float(v), int(g)) for v, g in
                                    zip(y[keep], gap, strict=True)]), back)


def test_static_calibration_removes_gain_and_offset() -> None:
    cal = LoadCellCalibration(gain=1.0056, offset_n=2.0)
    assert calibrate(1.0056 * 700.0 + 2.0, cal) == pytest.approx(700.0)
    arr = np.array([2.0, 1.0056 * 100 + 2.0])
    assert np.array_equal(calibrate_batch(arr, cal), np.array([calibrate(v, cal) for v in arr]))


def test_compliance_linear_and_table() -> None:
    lin = Compliance.linear(0.0117)
    assert lin.delta(9.80665 * 74.4) == pytest.approx(0.0117 * 74.4)
    tab = Compliance.from_table([(100.0, 0.1), (600.0, 0.6), (700.0, 0.9)])
    f = np.array([0.0, 50.0, 100.0, 650.0, 800.0])
    want = np.array([0.0, 0.05, 0.1, 0.75, 1.2])
    assert np.allclose(tab.delta_batch(f), want)
    assert np.array_equal(tab.delta_batch(f), np.array([tab.delta(float(v)) for v in f]))


def test_interpolation_scalar_equals_batch() -> None:
    rng = np.random.default_rng(2)
    xs = np.cumsum(rng.integers(900_000, 1_100_000, 500)).astype(np.int64)
    ys = rng.normal(size=500)
    x = np.sort(rng.integers(int(xs[0]) - 10, int(xs[-1]) + 10, 2000)).astype(np.int64)
    x[:3] = xs[:3]  # exact hits
    j = np.searchsorted(xs, x, side="right") - 1
    stream = [interp_scalar(int(a), xs.tolist(), ys.tolist(), int(b)) for a, b in
              zip(x, j, strict=True)]
    assert np.array_equal(np.array(stream), interp_batch(x, xs, ys))
