"""``harmonic_kf``: steady-state Kalman filter on the harmonic model."""

from __future__ import annotations

import math

import numpy as np

from loadcomp.processing.estimators import make_estimator
from loadcomp.processing.estimators.harmonic_kf import HarmonicKalman

from .helpers import TS, time_ns


def test_locks_on_to_the_commanded_motion() -> None:
    rate = 110.0
    t = np.arange(6000) * TS
    w = 2 * math.pi * rate / 60
    x = 3.0 - (70.0 / 4) * (1 - np.cos(w * t)) ** 2
    a_true = (
        2
        * 70.0
        * math.pi**2
        * (rate / 60) ** 2
        * (-np.cos(w * t) + np.cos(w * t) ** 2 - np.sin(w * t) ** 2)
    )
    _, _, a = make_estimator("harmonic_kf", rate_cpm=rate).batch(time_ns(len(t)), x)
    err = np.abs(a - a_true)
    assert np.max(err[:50]) > 1000.0  # starts unlocked
    assert np.max(err[-1000:]) < 1e-3 * np.abs(a_true).max()  # locked: no lag, no bias


def test_model_and_zero_delay() -> None:
    est = HarmonicKalman(rate_cpm=100.0, n_harmonics=3)
    f, c, q, r, cout = est.model()
    assert f.shape == (7, 7)
    np.testing.assert_array_equal(c, [[1, 1, 0, 1, 0, 1, 0]])
    # rotations are orthogonal
    np.testing.assert_allclose(f @ f.T, np.eye(7), atol=1e-12)
    assert abs(est.delay_samples) < 1e-6
