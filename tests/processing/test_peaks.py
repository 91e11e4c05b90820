"""Cycle detection, the peak estimator and the statistics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from loadcomp.processing.peaks import (
    CycleDetector,
    PeakParams,
    detect_cycles,
    fit_max,
    is_counted,
    summarize,
)


def _compressions(n: int, depth: float, rate_cpm: float) -> tuple[np.ndarray, np.ndarray]:
    """Approach from +20 mm, n compressions x = −(d/4)(1 − cos ωt)², retract; 250 Hz."""
    ts = 0.004
    per = 60.0 / rate_cpm
    w = 2 * math.pi / per
    t = np.arange(0, 2.0 + n * per + 2.0, ts)
    z = np.full(len(t), 20.0)
    a = (t >= 0.5) & (t < 1.5)
    u = (t[a] - 0.5) / 1.0
    z[a] = 20.0 * (1 - (10 * u**3 - 15 * u**4 + 6 * u**5))
    c = (t >= 1.5) & (t < 1.5 + n * per)
    z[c] = -(depth / 4) * (1 - np.cos(w * (t[c] - 1.5))) ** 2
    r = t >= 1.5 + n * per
    u = np.clip((t[r] - 1.5 - n * per) / 1.0, 0, 1)
    z[r] = 20.0 * (10 * u**3 - 15 * u**4 + 6 * u**5)
    return (t * 1e9).astype(np.int64), 600.0 + z


def test_every_compression_is_one_cycle_with_the_contact_zero_as_reference() -> None:
    t, z = _compressions(12, 50.0, 100.0)
    cyc = detect_cycles(t, z, 5.0, 300_000_000)
    assert len(cyc) == 12
    assert all(abs(c.z_ref - 600.0) < 1e-6 for c in cyc)
    assert all(abs(c.z_ref - c.z_bottom - 50.0) < 0.05 for c in cyc)
    per_ns = 0.6e9
    bottoms = np.array([c.t_bottom for c in cyc])
    assert np.allclose(np.diff(bottoms), per_ns, atol=4e6)
    det = CycleDetector(5.0, 300_000_000)
    assert [det.update(int(a), float(b)) for a, b in zip(t, z, strict=True)].count(None) == \
        len(t) - 12


def test_the_peak_fit_is_unbiased_where_a_plain_maximum_is_not() -> None:
    rng = np.random.default_rng(0)
    t = (np.arange(0, 0.6, 0.001) * 1e9).astype(np.int64)
    f0 = 700.0 * (1 - np.cos(2 * math.pi * t / 0.6e9)) ** 2 / 4
    fit, plain = [], []
    for _ in range(200):
        f = f0 + rng.normal(0, 0.4, len(t))
        pk = fit_max(t, f, 0, int(t[-1]), 25_000_000)
        assert pk is not None
        fit.append(pk[1])
        plain.append(f.max())
    assert abs(np.mean(fit) - 700.0) < 0.05
    assert np.mean(plain) - 700.0 > 0.3  # ≈ 1.1 σ of upward bias


def test_counting_and_statistics() -> None:
    p = PeakParams(count_last=30, skip_first=30)
    assert [is_counted(i, 60, p) for i in (30, 31, 60)] == [False, True, True]
    assert is_counted(31, 0, p) and not is_counted(30, 0, p)
    s = summarize([101.0, 103.0, 102.0, 104.0], [100.0] * 4, free_air=False)
    assert s.mean_dev_n == pytest.approx(2.5)
    assert s.mean_dev_pct == pytest.approx(2.5)
    sd = float(np.std([1.0, 3.0, 2.0, 4.0], ddof=1))
    assert s.u95_n == pytest.approx(2 * sd / 2)
    assert s.passed and s.mean_dev_kgf == pytest.approx(2.5 / 9.80665)
    bad = summarize([5.0] * 3, [0.0] * 3, free_air=True)
    assert bad.mean_dev_pct is None and bad.passed is False
