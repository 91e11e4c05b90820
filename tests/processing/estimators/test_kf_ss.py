"""``kf_ss``: the kf model with the DARE steady-state gain."""

from __future__ import annotations

import numpy as np

from loadcomp.processing.estimators import make_estimator
from loadcomp.processing.estimators.kf import ca_model
from loadcomp.processing.estimators.kf_ss import SteadyStateKalmanCA

from .helpers import TS, time_ns


def test_gain_solves_the_riccati_equation() -> None:
    est = SteadyStateKalmanCA(j_max_mm_s3=5.0e4)
    a, c, q, r = ca_model(TS, 5.0e4, 3.0, 0.2)
    from scipy.linalg import solve_discrete_are

    p = solve_discrete_are(a.T, c.T, q, np.array([[r]]))
    resid = a @ p @ a.T - a @ p @ c.T @ np.linalg.inv(c @ p @ c.T + r) @ c @ p @ a.T + q - p
    assert np.max(np.abs(resid)) <= 1e-8 * np.max(np.abs(p))
    k = (p @ c.T / (c @ p @ c.T + r))[:, 0]
    np.testing.assert_allclose(est.gain, k, rtol=1e-12)


def test_agrees_with_kf_once_the_gain_converged(
    noisy_compression: tuple[np.ndarray, np.ndarray],
) -> None:
    t_ns, y = noisy_compression
    _, _, a_kf = make_estimator("kf").batch(t_ns, y)
    _, _, a_ss = make_estimator("kf_ss").batch(t_ns, y)
    late = slice(1500, None)
    np.testing.assert_allclose(a_ss[late], a_kf[late], rtol=0, atol=1e-6 * np.abs(a_kf).max())
    assert np.max(np.abs(a_ss[:100] - a_kf[:100])) > 1e-3  # the start-up differs


def test_converges_on_a_quadratic() -> None:
    t = np.arange(1500) * TS
    y = 1.0 + 0.5 * 800.0 * t**2
    _, _, a = make_estimator("kf_ss").batch(time_ns(len(t)), y)
    np.testing.assert_allclose(a[1000:], 800.0, rtol=1e-6)
