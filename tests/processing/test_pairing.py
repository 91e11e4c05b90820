"""Delay matching by timestamps only, the late and stall rules, and delay identification."""

from __future__ import annotations

import numpy as np
import pytest

from loadcomp.calibration.delay import identify_delay
from loadcomp.processing.pairing import DelayMatcher, interp

I64 = np.int64


def _arr(*v: int) -> np.ndarray:
    return np.array(v, dtype=I64)


def _est(m: DelayMatcher, tau: int, a: float, recv: int, late: bool = False) -> None:
    m.add_estimates(_arr(tau), np.array([a]), _arr(recv), np.array([late]))


def test_a_force_sample_waits_for_the_estimate_of_its_own_time() -> None:
    m = DelayMatcher("x", delay_ns=10, bound_ns=1000)
    t, r = _arr(100), _arr(100)
    assert m.decide(t, r, 100)[0] == 0  # needs an estimate at τ ≥ 110
    _est(m, 105, 1.0, 105)
    assert m.decide(t, r, 100)[0] == 0
    _est(m, 115, 3.0, 115)
    n, a, late, used_late = m.decide(t, r, 100)
    assert n == 1 and not late[0] and not used_late[0]
    assert a[0] == pytest.approx(2.0)  # interpolated at 110


def test_an_estimate_received_after_the_bound_makes_the_sample_late() -> None:
    m = DelayMatcher("x", delay_ns=10, bound_ns=50)
    _est(m, 0, 7.0, 0)
    t, r = _arr(100, 140), _arr(100, 140)
    assert m.decide(t, r, 140)[0] == 0
    _est(m, 200, 9.0, 160)  # covers both targets, but received after 100 + 50
    n, a, late, _ = m.decide(t, r, 140)
    assert n == 2
    assert late.tolist() == [True, False] and a[0] == 7.0  # the newest received by 150
    assert m.late == 1


def test_when_estimates_stall_a_force_sample_received_two_bounds_later_releases() -> None:
    m = DelayMatcher("x", delay_ns=10, bound_ns=50)
    t, r = _arr(100), _arr(100)
    assert m.decide(t, r, 200)[0] == 0
    n, a, late, _ = m.decide(t, r, 201)  # a wrench received after 100 + 2·50
    assert n == 1 and late[0] and a[0] == 0.0
    smoother = DelayMatcher("rts", delay_ns=10, bound_ns=50, stall=False)
    assert smoother.decide(t, r, 10**12)[0] == 0  # a smoother's estimates come at the end


def test_the_decision_does_not_depend_on_how_the_samples_are_grouped() -> None:
    rng = np.random.default_rng(4)
    tau = np.cumsum(rng.integers(3_900_000, 4_100_000, 3000)).astype(I64)
    a = np.sin(np.arange(3000) * 0.05) * 1e4
    t_f = np.cumsum(rng.integers(950_000, 1_050_000, 11_000)).astype(I64) + tau[0]
    t_f = t_f[t_f + 4_000_000 <= tau[-1]]

    def run(step_f: int, step_e: int) -> np.ndarray:
        m = DelayMatcher("x", delay_ns=4_000_000, bound_ns=10**12)
        got: list[np.ndarray] = []
        pend = 0
        ei = 0
        for fi in range(0, len(t_f), step_f):
            hi = t_f[min(fi + step_f, len(t_f)) - 1]
            while ei < len(tau) and tau[ei] <= hi + 4_000_000:
                e1 = min(ei + step_e, len(tau))
                m.add_estimates(tau[ei:e1], a[ei:e1], tau[ei:e1], np.zeros(e1 - ei, bool))
                ei = e1
            end = min(fi + step_f, len(t_f))
            n, av, _, _ = m.decide(t_f[pend:end], t_f[pend:end], int(t_f[end - 1]))
            got.append(av)
            pend += n
        return np.concatenate(got)

    one = run(1, 1)
    assert np.array_equal(one, interp(t_f[:len(one)] + 4_000_000, tau, a))
    grouped = run(97, 13)
    n = min(len(grouped), len(one))
    assert np.array_equal(grouped[:n], one[:n])
    assert n >= len(t_f) - 2


def test_identify_delay_finds_the_lag_of_a_delayed_estimate() -> None:
    ts = 0.004
    tau = (np.arange(5000) * 4_000_000).astype(I64)
    f = 2.0  # Hz
    true_lag_s = 0.0173  # 4.325 samples
    a_est = 8000 * np.cos(2 * np.pi * f * (tau / 1e9 - true_lag_s))  # describes τ − lag
    t_f = (np.arange(19_000) * 1_000_000 + 200_000_000).astype(I64)
    m = 4.5
    rng = np.random.default_rng(0)
    f_mes = -m * 8000 * np.cos(2 * np.pi * f * t_f / 1e9) * 1e-3 + rng.normal(0, 0.15, len(t_f))
    fit = identify_delay("x", t_f, f_mes, m, tau, a_est, ts)
    assert fit.delay_samples == pytest.approx(true_lag_s / ts, abs=0.03)
    assert fit.rms_n < 0.3


@pytest.mark.parametrize("stall", [True, False])
def test_the_quick_check_agrees_with_the_decision_on_the_first_pending_sample(stall: bool) -> None:
    """``can_decide`` (the node skips ``decide`` when it is False) says exactly whether
    ``decide`` decides at least one sample, through estimates arriving late, early and never."""
    rng = np.random.default_rng(7)
    m = DelayMatcher("x", delay_ns=40, bound_ns=300, stall=stall)
    tau = 0
    for _ in range(400):
        t0 = int(rng.integers(0, 2000))
        t = np.sort(t0 + rng.integers(0, 200, size=3)).astype(I64)
        recv = t + rng.integers(0, 50, size=3)
        newest = int(recv[-1] + rng.integers(0, 1500))
        expect = m.decide(t, recv, newest)[0] > 0
        assert m.can_decide(int(t[0]), int(recv[0]), newest) == expect
        if rng.random() < 0.3:
            tau += int(rng.integers(1, 120))
            _est(m, tau, 1.0, tau + int(rng.integers(0, 600)))
