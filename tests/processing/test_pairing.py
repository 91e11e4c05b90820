"""Delay matching by timestamps only, the late bound, and delay identification."""

from __future__ import annotations

import numpy as np
import pytest

from loadcomp.processing.compensation import DelayMatcher, identify_delay, interp_batch


def test_a_force_sample_waits_for_the_estimate_of_its_own_time() -> None:
    m = DelayMatcher("x", delay_ns=10, bound_ns=1000)
    m.add_force(100, "a")
    assert m.ready(100) == []  # needs an estimate at τ ≥ 110
    m.add_estimate(105, 1.0)
    assert m.ready(None) == []
    m.add_estimate(115, 3.0)
    (ref, t, a, late), = m.ready(None)
    assert (ref, t, late) == ("a", 100, False)
    assert a == pytest.approx(2.0)  # interpolated at 110


def test_the_bound_releases_with_the_newest_estimate_and_flags_it() -> None:
    m = DelayMatcher("x", delay_ns=10, bound_ns=50)
    m.add_estimate(0, 7.0)
    m.add_force(100, "a")
    m.add_force(140, "b")
    assert m.ready(140) == []
    m.add_force(151, "c")
    out = m.ready(151)
    assert [(r[0], r[2], r[3]) for r in out] == [("a", 7.0, True)]
    assert m.late == 1


def test_streaming_pairing_equals_the_vectorised_one() -> None:
    rng = np.random.default_rng(4)
    tau = np.cumsum(rng.integers(3_900_000, 4_100_000, 3000)).astype(np.int64)
    a = np.sin(np.arange(3000) * 0.05) * 1e4
    t_f = np.cumsum(rng.integers(950_000, 1_050_000, 11_000)).astype(np.int64) + tau[0]
    t_f = t_f[t_f + 4_000_000 <= tau[-1]]
    m = DelayMatcher("x", delay_ns=4_000_000, bound_ns=10**12)
    got: list[float] = []
    ei = 0
    for t in t_f.tolist():  # estimates arrive as the poses do, forces in between
        m.add_force(t, None)
        while ei < len(tau) and tau[ei] <= t + 4_000_000:
            m.add_estimate(int(tau[ei]), float(a[ei]))
            ei += 1
        got += [r[2] for r in m.ready(t)]
    got += [r[2] for r in m.ready(None)]
    m.add_estimate(int(tau[ei]), float(a[ei]))
    got += [r[2] for r in m.ready(None)]
    assert np.array_equal(np.array(got), interp_batch(t_f + 4_000_000, tau, a))


def test_identify_delay_finds_the_lag_of_a_delayed_estimate() -> None:
    ts = 0.004
    tau = (np.arange(5000) * 4_000_000).astype(np.int64)
    f = 2.0  # Hz
    true_lag_s = 0.0173  # 4.325 samples
    a_est = 8000 * np.cos(2 * np.pi * f * (tau / 1e9 - true_lag_s))  # describes τ − lag
    t_f = (np.arange(19_000) * 1_000_000 + 200_000_000).astype(np.int64)
    m = 4.5
    rng = np.random.default_rng(0)
    f_mes = -m * 8000 * np.cos(2 * np.pi * f * t_f / 1e9) * 1e-3 + rng.normal(0, 0.15, len(t_f))
    fit = identify_delay("x", t_f, f_mes, m, tau, a_est, ts)
    assert fit.delay_samples == pytest.approx(true_lag_s / ts, abs=0.03)
    assert fit.rms_n < 0.3
