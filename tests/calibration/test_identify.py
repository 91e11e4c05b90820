"""Identification from arrays: each function recovers what was put into synthetic data that it
was not told, and says how well."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import lfilter

from loadcomp.calibration.identify import (
    fit_arm_mode,
    loadcell_filter,
    stationary_stretch,
    stream_period,
)
from loadcomp.processing.estimators.arm import ArmModel, arm_acceleration
from loadcomp.processing.loadcell import Defilter, stage_hz


def test_stream_period_finds_the_real_egm_cycle_under_one_sided_jitter() -> None:
    rng = np.random.default_rng(3)
    n = 5000
    seq = np.arange(n, dtype=np.int64) + 17
    recv = (5e9 + seq * 4.032e6 + rng.exponential(0.3e6, n)).astype(np.int64)
    fit = stream_period(seq, recv)
    assert fit.period_s == pytest.approx(4.032e-3, rel=2e-5)
    assert 0 < fit.u_period_s < 1e-8
    with pytest.raises(ValueError, match="does not increase"):
        stream_period(seq[::-1], recv)


def test_stationary_stretch_is_the_longest_still_run() -> None:
    t = np.arange(3000, dtype=np.int64) * 4_000_000
    z = np.zeros(3000)
    z[500:1000] = np.linspace(0, -50, 500)
    z[1000:] = -50.0
    z[2500:] += np.linspace(0, 10, 500)
    a, b = stationary_stretch(t, z)
    assert abs(a - int(t[1000])) <= 4 * 4_000_000 and abs(b - int(t[2500])) <= 4 * 4_000_000


def _box(x: np.ndarray, stages: int, cutoff: float, div: int) -> np.ndarray:
    """A low-pass of ``stages`` sections on 7 kHz ticks, every ``div``-th sample kept."""
    alpha = 1.0 - math.exp(-2 * math.pi * stage_hz(cutoff, stages) / 7000.0)
    for _ in range(stages):
        x = lfilter([alpha], [1.0, alpha - 1.0], x, zi=[(1 - alpha) * x[0]])[0]
    return x[::div]


@pytest.mark.parametrize(("stages", "cutoff"), [(1, 8.0), (2, 8.0), (2, 18.0), (3, 8.0)])
def test_loadcell_filter_tells_the_structure_from_the_noise(stages: int, cutoff: float) -> None:
    rng = np.random.default_rng(stages)
    x = -60.0 + rng.normal(0, 0.6, 7000 * 30)  # 30 s at rest, white gauge noise
    y = _box(x, stages, cutoff, 7) + rng.normal(0, 0.02, 30000)
    fit = loadcell_filter(y, 1000.0, 8.0)  # the box reports 8 Hz whatever it does
    assert fit.stages == stages
    assert fit.cutoff_hz == pytest.approx(cutoff, rel=0.1)
    assert fit.second_db > fit.residual_db


def test_cascade_defilter_recovers_the_force_and_splits_alike() -> None:
    rng = np.random.default_rng(0)
    n = 7000 * 6
    t = np.arange(n) / 7000.0
    x = 700.0 * np.maximum(np.sin(2 * np.pi * 1.6 * t), 0.0) ** 2 + rng.normal(0, 0.6, n)
    y = _box(x, 2, 8.0, 7)
    seq = np.arange(0, n, 7, dtype=np.int64)
    cut = slice(2000, None)
    good = Defilter(8.0, 2, 100.0).run(y, seq)
    wrong = Defilter(8.0).run(y, seq)  # the first-order model of the same setting
    peak = 700.0  # the noise-free peak
    assert abs(good[cut].max() - peak) < 0.25 * abs(wrong[cut].max() - peak)
    assert abs(good[cut].max() - peak) < 1.5  # N (noise on the peak sample included)
    d = Defilter(8.0, 2, 100.0)
    chunks = np.concatenate([d.run(y[a:a + 333], seq[a:a + 333]) for a in range(0, len(y), 333)])
    assert np.array_equal(chunks, good)


def test_arm_model_update_and_batch_agree_and_settle() -> None:
    rng = np.random.default_rng(1)
    y = np.cumsum(rng.normal(0, 0.1, 800))
    t = np.arange(800, dtype=np.int64) * 4_000_000
    est = ArmModel(0.004, 7.0, 0.1)
    one = np.array([est.update(int(a), float(b))[2] for a, b in zip(t, y, strict=True)])
    assert np.allclose(one, est.batch(t, y)[2], rtol=0, atol=1e-9)
    step = np.r_[np.zeros(10), np.ones(1500)]  # a step of the motor side: rings at f, settles
    p, _, a = ArmModel(0.004, 7.0, 0.1).batch(t[:1] + np.arange(1510), step)
    assert p[-1] == pytest.approx(1.0, abs=1e-4)
    zc = np.flatnonzero(np.diff(np.sign(a[20:400])) != 0)
    period = 2 * np.median(np.diff(zc)) * 0.004
    assert 1 / period == pytest.approx(7.0 * math.sqrt(1 - 0.01), rel=0.05)


def test_fit_arm_mode_recovers_the_mode_and_beats_a_rigid_arm() -> None:
    ts = 0.004032
    n = 3000
    tk = np.arange(n) * ts
    on = tk > 1.0  # strokes after a rest, with harmonics (one sine alone cannot tell f from D)
    q = on * (-40.0 * (1 - np.cos(2 * np.pi * 2.0 * tk)) + 2.0 * np.sin(2 * np.pi * 6.0 * tk)
              + 0.5 * np.sin(2 * np.pi * 13.0 * tk))
    a_tool = arm_acceleration(q, ts, 9.0, 0.08)
    tau = (np.arange(n) * ts * 1e9).astype(np.int64)
    tf = np.arange(int(1.2e9), int(tau[-1]) - int(1e8), 1_000_000, dtype=np.int64)
    m = 6.3
    delay = 0.006
    f = -m * np.interp(tf - delay * 1e9, tau, a_tool) * 1e-3
    fit = fit_arm_mode(tau, q, tf, f, m, ts)
    assert fit.f_hz == pytest.approx(9.0, rel=0.03)
    assert fit.zeta == pytest.approx(0.08, rel=0.15)
    assert fit.delay_s == pytest.approx(-delay, abs=0.001)
    assert fit.rms_n < 0.1 * fit.rms_rigid_n
