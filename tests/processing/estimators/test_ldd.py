"""``ldd``: Euler-discretised linear tracking double differentiator."""

from __future__ import annotations

import numpy as np

from loadcomp.processing.estimators import make_estimator

from .helpers import TS, scaled_close, time_ns


def published_ldd(y: np.ndarray, b1: float = 3, b2: float = 4, b3: float = 3, r: float = 75):
    """A literal transcription of the published equations."""
    p, v, a = float(y[0]), 0.0, 0.0
    out = []
    for yk in y:
        eps = p - yk
        p, v, a = (
            p + TS * v,
            v + TS * a,
            a + TS * (-b1 * r**3 * eps - b2 * r**2 * v - b3 * r * a),
        )
        out.append((p, v, a))
    return np.array(out)


def test_equals_the_published_equations(noisy_compression: tuple[np.ndarray, np.ndarray]) -> None:
    t_ns, y = noisy_compression
    ref = published_ldd(y)
    est = make_estimator("ldd")
    s = np.array([est.update(int(t), float(v)) for t, v in zip(t_ns, y, strict=True)])
    for i in range(3):
        scaled_close(s[:, i], ref[:, i], 1e-12)


def test_other_gains_are_used() -> None:
    y = np.sin(np.arange(300) * 0.05) * 10.0
    ref = published_ldd(y, 2.0, 3.0, 2.5, 40.0)
    _, _, a = make_estimator("ldd", beta1=2.0, beta2=3.0, beta3=2.5, r=40.0).batch(
        time_ns(len(y)), y
    )
    scaled_close(a, ref[:, 2], 1e-9)


def test_converges_on_a_quadratic() -> None:
    t = np.arange(400) * TS
    y = 100.0 + 10.0 * t + 0.5 * 2500.0 * t**2
    _, _, a = make_estimator("ldd").batch(time_ns(len(t)), y)
    np.testing.assert_allclose(a[200:], 2500.0, rtol=1e-6)
    assert abs(a[5] - 2500.0) > 100.0  # it does take time to get there
