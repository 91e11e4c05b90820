"""Load-cell filter inversion, static calibration, compliance, interpolation: right, and the same
however the samples come in chunks."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lfilter

from loadcomp.processing.compliance import Compliance
from loadcomp.processing.loadcell import Defilter, LoadCellCalibration
from loadcomp.processing.pairing import interp


def _lowpass(x: np.ndarray, ticks: np.ndarray, fc: float) -> np.ndarray:
    """The box's first-order filter, input held over each step of ``ticks`` 7 kHz ticks."""
    y = np.empty(len(x))
    y[0] = x[0]
    for j in range(1, len(x)):
        b = np.exp(-2 * np.pi * fc * ticks[j] / 7000.0)
        y[j] = b * y[j - 1] + (1 - b) * x[j]
    return y


@pytest.mark.parametrize("step", [7, 1])  # 1 kHz and 7 kHz records
def test_defilter_inverts_the_first_order_low_pass_exactly(step: int) -> None:
    rng = np.random.default_rng(0)
    n = 4000
    x = 500 * np.sin(np.arange(n) * 0.0126 * step / 7) ** 2 + rng.normal(0, 0.15, n)
    seq = 1000 + np.arange(n, dtype=np.int64) * step
    y = _lowpass(x, np.r_[0, np.diff(seq)], 8.0)
    back = Defilter(8.0).run(y, seq)
    assert np.max(np.abs(back[1:] - x[1:])) < 1e-6
    d = Defilter(8.0)
    chunked = np.concatenate([d.run(y[a:a + 37], seq[a:a + 37]) for a in range(0, n, 37)])
    assert np.array_equal(chunked, back)
    if step == 7:  # the 1 kHz first-order filter in its usual form, α = 1 − exp(−2π·8/1000)
        alpha = 1.0 - np.exp(-2 * np.pi * 8.0 / 1000.0)
        y2 = lfilter([alpha], [1.0, alpha - 1.0], x, zi=[(1.0 - alpha) * x[0]])[0]
        assert np.max(np.abs(Defilter(8.0).run(y2, seq)[1:] - x[1:])) < 1e-6


def test_defilter_after_a_gap_assumes_a_held_input() -> None:
    x = np.full(50, 10.0)
    x[20:] = 30.0
    seq = np.arange(50, dtype=np.int64) * 7
    y = _lowpass(x, np.r_[0, np.diff(seq)], 8.0)
    keep = np.r_[0:25, 28:50]  # records 25..27 lost: the box's clock says how long
    back = Defilter(8.0).run(y[keep], seq[keep])
    assert back[25] == pytest.approx(30.0)
    d = Defilter(8.0)
    one = np.concatenate([d.run(y[keep][i:i + 1], seq[keep][i:i + 1]) for i in range(len(keep))])
    assert np.array_equal(one, back)
    # a restart of the box (its counter jumps back): the first record is taken as it is
    again = Defilter(8.0)
    again.run(y[:10], seq[:10])
    assert again.run(y[10:11], np.array([3], dtype=np.int64))[0] == y[10]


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
