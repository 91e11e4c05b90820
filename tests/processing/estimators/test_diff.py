"""``diff``: second-order backward difference."""

from __future__ import annotations

import numpy as np
import pytest

from loadcomp.processing.estimators import make_estimator

from .helpers import TS, time_ns


def test_quadratic_acceleration_is_exact_after_two_samples() -> None:
    t = np.arange(200) * TS
    y = 3.0 + 20.0 * t + 0.5 * 1234.0 * t**2
    p, v, a = make_estimator("diff").batch(time_ns(len(t)), y)
    np.testing.assert_allclose(a[2:], 1234.0, rtol=1e-6)
    np.testing.assert_array_equal(a[:2], [0.0, 0.0])
    np.testing.assert_array_equal(p, y)
    np.testing.assert_allclose(v[1:], np.diff(y) / TS, rtol=1e-12)


def test_cubic_lags_exactly_one_sample() -> None:
    t = np.arange(100) * TS
    j = 5.0e4
    y = j * t**3 / 6.0
    _, _, a = make_estimator("diff").batch(time_ns(len(t)), y)
    # (y(k) − 2y(k−1) + y(k−2))/Ts² = j·t(k−1): the acceleration one sample back
    np.testing.assert_allclose(a[2:], j * t[1:-1], rtol=1e-6, atol=1e-6)
    assert make_estimator("diff").delay_samples == 1.0


def test_warm_up_outputs() -> None:
    est = make_estimator("diff")
    assert est.update(0, 5.0) == (5.0, 0.0, 0.0)
    p, v, a = est.update(4_000_000, 6.0)
    assert (p, a) == (6.0, 0.0)
    assert v == pytest.approx(250.0)
    assert est.update(8_000_000, 8.0)[2] == pytest.approx(1.0 / TS**2)
