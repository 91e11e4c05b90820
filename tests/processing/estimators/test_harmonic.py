"""``harmonic``: sliding least-squares fit of the compression harmonics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from loadcomp.analysis.study import compression_signal
from loadcomp.processing.estimators import make_estimator

from .helpers import TS, time_ns


def steady_motion(rate_cpm: float, depth: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """x and a of the compression motion running since before t = 0 (no start)."""
    t = np.arange(n) * TS + 0.123
    w = 2 * math.pi * rate_cpm / 60
    x = -(depth / 4) * (1 - np.cos(w * t)) ** 2
    a = (
        2
        * depth
        * math.pi**2
        * (rate_cpm / 60) ** 2
        * (-np.cos(w * t) + np.cos(w * t) ** 2 - np.sin(w * t) ** 2)
    )
    return x, a


@pytest.mark.parametrize("rate", [80.0, 100.0, 120.0])
def test_exact_on_the_commanded_motion_with_no_lag(rate: float) -> None:
    x, a_true = steady_motion(rate, 60.0, 800)
    est = make_estimator("harmonic", rate_cpm=rate)
    _, _, a = est.batch(time_ns(len(x)), x)
    w = est.warmup_samples  # type: ignore[attr-defined]
    np.testing.assert_allclose(a[w:], a_true[w:], atol=1e-6 * np.abs(a_true).max())
    assert abs(est.delay_samples) < 1e-6


def test_lag_shifts_the_estimate() -> None:
    x, a_true = steady_motion(100.0, 50.0, 600)
    est = make_estimator("harmonic", rate_cpm=100.0, window=40, lag=6)
    _, v, a = est.batch(time_ns(len(x)), x)
    np.testing.assert_allclose(a[39:], a_true[33:-6], atol=1e-6 * np.abs(a_true).max())
    assert est.delay_samples == pytest.approx(6.0, abs=1e-6)


def test_a_few_percent_rate_error_costs_little() -> None:
    x, a_true = steady_motion(105.0, 60.0, 1500)
    _, _, a = make_estimator("harmonic", rate_cpm=100.0).batch(time_ns(len(x)), x)
    assert np.max(np.abs(a[100:] - a_true[100:])) < 0.015 * np.abs(a_true).max()


def test_forgets_the_start_after_one_window() -> None:
    t, x, a_true = compression_signal(80.0, 120.0, 4, TS, 0.5)
    est = make_estimator("harmonic", rate_cpm=120.0, window=30)
    _, _, a = est.batch(time_ns(len(t)), x)
    start = int(round(0.5 / TS))
    err = np.abs(a - a_true)
    assert np.max(err[:start]) < 1e-6  # at rest
    assert np.max(err[start : start + 30]) > 10.0  # the window straddles the start
    assert np.max(err[start + 30 :]) < 1e-6 * np.abs(a_true).max()


def test_third_harmonic_model_still_exact() -> None:
    x, a_true = steady_motion(90.0, 50.0, 600)
    _, _, a = make_estimator("harmonic", rate_cpm=90.0, n_harmonics=3, window=40).batch(
        time_ns(len(x)), x
    )
    np.testing.assert_allclose(a[39:], a_true[39:], atol=1e-5 * np.abs(a_true).max())
