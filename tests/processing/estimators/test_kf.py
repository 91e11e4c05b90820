"""``kf``: constant-acceleration Kalman filter, against filterpy."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from loadcomp.processing.estimators import make_estimator
from loadcomp.processing.estimators.kf import KalmanFilterCA

from .helpers import TS, scaled_close, time_ns


def filterpy_run(est: KalmanFilterCA, y: np.ndarray) -> np.ndarray:
    a, c, q, r = est.matrices()
    kf = KalmanFilter(dim_x=3, dim_z=1)
    kf.F, kf.H, kf.Q, kf.R = a, c, q, np.array([[r]])
    kf.x = np.array([[y[0]], [0.0], [0.0]])
    kf.P = est.initial_covariance()
    out = [kf.x[:, 0].copy()]
    for z in y[1:]:
        kf.predict()
        kf.update(np.array([[z]]))
        out.append(kf.x[:, 0].copy())
    return np.array(out)


def test_published_model() -> None:
    est = KalmanFilterCA()
    a, c, q, r = est.matrices()
    g = np.array([[TS**2 / 2], [TS], [1.0]])
    np.testing.assert_allclose(a, [[1, TS, TS**2 / 2], [0, 1, TS], [0, 0, 1]])
    np.testing.assert_array_equal(c, [[1, 0, 0]])
    np.testing.assert_allclose(q, g @ g.T * (TS * 17000.0 / 3.0) ** 2)
    assert r == pytest.approx(0.2**2 / 12)


@pytest.mark.parametrize("params", [{}, {"j_max_mm_s3": 2.0e5, "p0_acc_mm_s2": 5000.0}])
def test_equals_filterpy(
    params: dict[str, float], noisy_compression: tuple[np.ndarray, np.ndarray]
) -> None:
    t_ns, y = noisy_compression
    est = make_estimator("kf", **params)
    assert isinstance(est, KalmanFilterCA)
    assert len(y) > 3 * len(est.gains)  # the time-varying and the converged part
    ref = filterpy_run(est, y)
    s = np.array([est.update(int(t), float(v)) for t, v in zip(t_ns, y, strict=True)])
    b = np.column_stack(est.batch(t_ns, y))
    for i in range(3):
        scaled_close(s[:, i], ref[:, i], 1e-9)
        scaled_close(b[:, i], ref[:, i], 1e-9)


def test_gain_converges_to_the_dare_gain() -> None:
    kf = KalmanFilterCA()
    ss = make_estimator("kf_ss")
    assert 10 < len(kf.gains) < 5000
    np.testing.assert_allclose(kf.steady_state_gain, ss.gain, rtol=1e-9)  # type: ignore[attr-defined]
    first = np.array(kf.gains[0])
    assert np.all(np.abs(first - kf.steady_state_gain) > 1e-3 * np.abs(first))  # time-varying


def test_converges_on_a_quadratic() -> None:
    t = np.arange(1500) * TS
    y = 50.0 - 20.0 * t - 0.5 * 3000.0 * t**2
    p, v, a = make_estimator("kf").batch(time_ns(len(t)), y)
    np.testing.assert_allclose(a[1000:], -3000.0, rtol=1e-6)
    np.testing.assert_allclose(v[1000:], -20.0 - 3000.0 * t[1000:], rtol=1e-6)
    np.testing.assert_allclose(p[1000:], y[1000:], rtol=1e-9)
