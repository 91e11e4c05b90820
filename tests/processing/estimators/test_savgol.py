"""``savgol``: causal Savitzky–Golay differentiator."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import savgol_filter

from loadcomp.processing.estimators import make_estimator

from .helpers import TS, scaled_close, time_ns


def quartic(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    c = [2.0, -50.0, 900.0, -6.0e3, 4.0e4]
    y = sum(ci * t**i for i, ci in enumerate(c))
    v = c[1] + 2 * c[2] * t + 3 * c[3] * t**2 + 4 * c[4] * t**3
    a = 2 * c[2] + 6 * c[3] * t + 12 * c[4] * t**2
    return y, v, a


@pytest.mark.parametrize(("window", "lag"), [(21, 10), (21, 0), (15, 3)])
def test_exact_for_polynomials_at_the_lagged_time(window: int, lag: int) -> None:
    t = np.arange(200) * TS
    y, v_true, a_true = quartic(t)
    est = make_estimator("savgol", window=window, polyorder=4, lag=lag)
    p, v, a = est.batch(time_ns(len(t)), y)
    k = np.arange(window - 1, len(t))
    np.testing.assert_allclose(a[k], a_true[k - lag], rtol=1e-6, atol=1e-4)
    np.testing.assert_allclose(v[k], v_true[k - lag], rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(p[k], y[k - lag], rtol=1e-9, atol=1e-9)
    assert est.warmup_samples == window - 1  # type: ignore[attr-defined]
    np.testing.assert_array_equal(a[: window - 1], 0.0)


def test_centred_equals_scipy_savgol_filter(
    noisy_compression: tuple[np.ndarray, np.ndarray],
) -> None:
    t_ns, y = noisy_compression
    est = make_estimator("savgol", window=25, polyorder=4, lag=12)
    _, _, a = est.batch(t_ns, y)
    ref = savgol_filter(y, 25, 4, deriv=2, delta=TS)
    # causal output at k is the centred fit of k − 12
    scaled_close(a[24:], ref[12:-12], 1e-9)
    assert est.delay_samples == pytest.approx(12.0, abs=1e-9)


def test_non_centred_delay_is_close_to_the_lag() -> None:
    assert make_estimator("savgol", window=21, polyorder=4, lag=4).delay_samples == pytest.approx(
        4.0, abs=0.25
    )
