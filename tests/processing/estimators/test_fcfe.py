"""``fcfe``: 4th-order polynomial through the current and 4 previous samples."""

from __future__ import annotations

import numpy as np
import pytest

from loadcomp.processing.estimators import make_estimator
from loadcomp.processing.estimators.fcfe import FCFE_INVERSE, FCFE_MATRIX

from .helpers import TS, scaled_close, time_ns


def test_published_matrix() -> None:
    np.testing.assert_array_equal(FCFE_MATRIX[0], [1, 1, 1, 1])
    np.testing.assert_array_equal(FCFE_MATRIX[3], [4, 16, 64, 256])
    np.testing.assert_allclose(FCFE_INVERSE @ FCFE_MATRIX, np.eye(4), atol=1e-12)


def test_quadratic_acceleration_is_exact_once_warmed_up() -> None:
    t = np.arange(100) * TS
    y = -7.0 + 30.0 * t - 0.5 * 4321.0 * t**2
    _, v, a = make_estimator("fcfe").batch(time_ns(len(t)), y)
    np.testing.assert_allclose(a[4:], -4321.0, rtol=1e-6)
    np.testing.assert_allclose(v[4:], 30.0 - 4321.0 * t[4:], rtol=1e-6, atol=1e-6)
    np.testing.assert_array_equal(a[:4], 0.0)


def test_quartic_is_exact_at_the_current_sample() -> None:
    t = np.arange(60) * TS
    c = [1.0, -2.0e2, 3.0e3, -4.0e4, 5.0e5]
    y = sum(ci * t**i for i, ci in enumerate(c))
    a_true = 2 * c[2] + 6 * c[3] * t + 12 * c[4] * t**2
    _, _, a = make_estimator("fcfe").batch(time_ns(len(t)), y)
    np.testing.assert_allclose(a[4:], a_true[4:], rtol=1e-6, atol=1e-3)


def test_equals_per_sample_linalg_solve(noisy_compression: tuple[np.ndarray, np.ndarray]) -> None:
    """The published method, solved per sample with numpy: the same estimates."""
    t_ns, y = noisy_compression
    _, v, a = make_estimator("fcfe").batch(t_ns, y)
    ref_a = np.zeros_like(y)
    ref_v = np.zeros_like(y)
    tt = 4 * TS
    for k in range(4, len(y)):
        w = y[k - 4 : k + 1]
        a1, a2, a3, a4 = np.linalg.solve(FCFE_MATRIX, w[1:] - w[0]) / TS ** np.arange(1, 5)
        ref_a[k] = 2 * a2 + 6 * a3 * tt + 12 * a4 * tt**2
        ref_v[k] = a1 + 2 * a2 * tt + 3 * a3 * tt**2 + 4 * a4 * tt**3
    scaled_close(a, ref_a, 1e-9)
    scaled_close(v, ref_v, 1e-9)


def test_zero_delay_and_noise_gain() -> None:
    est = make_estimator("fcfe")
    assert abs(est.delay_samples) < 0.01
    _, ca = est.coefficients()  # type: ignore[attr-defined]
    assert np.sqrt(np.sum(ca**2)) * TS**2 == pytest.approx(14.0, rel=0.01)
