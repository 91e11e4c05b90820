"""Load-cell filter inversion, static calibration, compliance, interpolation: right, and the same
however the samples come in chunks."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lfilter

from loadcomp.processing.compliance import Compliance
from loadcomp.processing.loadcell import Defilter, LoadCellCalibration
from loadcomp.processing.pairing import interp


def test_defilter_inverts_the_first_order_low_pass_exactly() -> None:
    alpha = LoadCellCalibration(filter_hz=8.0, rate_hz=1000.0).alpha
    assert alpha == pytest.approx(1.0 - np.exp(-2 * np.pi * 8.0 / 1000.0))
    rng = np.random.default_rng(0)
    x = 500 * np.sin(np.arange(4000) * 0.0126) ** 2 + rng.normal(0, 0.15, 4000)
    y = lfilter([alpha], [1.0, alpha - 1.0], x, zi=[(1.0 - alpha) * x[0]])[0]
    gap = np.zeros(4000, dtype=np.int64)
    back = Defilter(alpha).run(y, gap)
    assert np.max(np.abs(back[1:] - x[1:])) < 1e-9
    d = Defilter(alpha)
    chunked = np.concatenate([d.run(y[a:a + 37], gap[a:a + 37]) for a in range(0, 4000, 37)])
    assert np.array_equal(chunked, back)


def test_defilter_after_a_gap_assumes_a_held_input() -> None:
    alpha = 0.05
    x = np.full(50, 10.0)
    x[20:] = 30.0
    y = lfilter([alpha], [1.0, alpha - 1.0], x, zi=[(1.0 - alpha) * x[0]])[0]
    keep = np.r_[0:25, 28:50]  # samples 25..27 lost
    gap = np.zeros(len(keep), dtype=np.int64)
    gap[25] = 3
    back = Defilter(alpha).run(y[keep], gap)
    assert back[25] == pytest.approx(30.0)
    d = Defilter(alpha)
    one = np.concatenate([d.run(y[keep][i:i + 1], gap[i:i + 1]) for i in range(len(keep))])
    assert np.array_equal(one, back)


def test_static_calibration_removes_gain_and_offset() -> None:
    cal = LoadCellCalibration(gain=1.0056, offset_n=2.0)
    assert cal.calibrate(np.array([1.0056 * 700.0 + 2.0]))[0] == pytest.approx(700.0)


def test_compliance_linear_and_table() -> None:
    lin = Compliance.linear(0.0117)
    assert lin.delta_at(9.80665 * 74.4) == pytest.approx(0.0117 * 74.4)
    tab = Compliance.from_table([(100.0, 0.1), (600.0, 0.6), (700.0, 0.9)])
    f = np.array([0.0, 50.0, 100.0, 650.0, 800.0])
    want = np.array([0.0, 0.05, 0.1, 0.75, 1.2])
    assert np.allclose(tab.delta(f), want)
    assert [tab.delta_at(float(v)) for v in f] == tab.delta(f).tolist()


def test_interpolation_between_samples_at_hits_and_outside() -> None:
    xs = np.array([10, 20, 40], dtype=np.int64)
    ys = np.array([1.0, 3.0, -1.0])
    x = np.array([0, 10, 15, 20, 30, 40, 99], dtype=np.int64)
    assert interp(x, xs, ys).tolist() == [1.0, 1.0, 2.0, 3.0, 1.0, -1.0, -1.0]
    assert interp(np.array([5, 50]), xs[:1], ys[:1]).tolist() == [1.0, 1.0]
