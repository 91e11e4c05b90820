"""``rts``: RTS smoother (non-causal), against filterpy's rts_smoother."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from loadcomp.processing.estimators import ESTIMATORS, make_estimator
from loadcomp.processing.estimators.rts import RtsSmoother

from .helpers import TS, scaled_close, time_ns


def test_non_causal_update_raises() -> None:
    est = make_estimator("rts")
    assert ESTIMATORS["rts"].causal is False and type(est).causal is False
    with pytest.raises(NotImplementedError, match="non-causal"):
        est.update(0, 1.0)


def midpoint(s: np.ndarray) -> np.ndarray:
    out = s.copy()
    out[:-1] = 0.5 * (s[:-1] + s[1:])
    out[1:-2] = (9.0 * (s[1:-2] + s[2:-1]) - (s[:-3] + s[3:])) / 16.0
    return out


@pytest.mark.parametrize("params", [{}, {"j_max_mm_s3": 17000.0}])
def test_equals_filterpy_rts_smoother(
    params: dict[str, float], noisy_compression: tuple[np.ndarray, np.ndarray]
) -> None:
    t_ns, y = noisy_compression
    est = make_estimator("rts", **params)
    assert isinstance(est, RtsSmoother)
    kfe = est._kf
    a, c, q, r = kfe.matrices()
    kf = KalmanFilter(dim_x=3, dim_z=1)
    kf.F, kf.H, kf.Q, kf.R = a, c, q, np.array([[r]])
    kf.x = np.array([[y[0]], [0.0], [0.0]])
    kf.P = kfe.initial_covariance()
    xs, ps = [kf.x.copy()], [kf.P.copy()]
    for z in y[1:]:
        kf.predict()
        kf.update(np.array([[z]]))
        xs.append(kf.x.copy())
        ps.append(kf.P.copy())
    sx, _, _, _ = kf.rts_smoother(np.array(xs), np.array(ps))
    sx = sx[:, :, 0]
    p, v, acc = est.batch(t_ns, y)
    scaled_close(p, sx[:, 0], 1e-9)
    scaled_close(v, sx[:, 1], 1e-9)
    scaled_close(acc, midpoint(sx[:, 2]), 1e-9)


def test_zero_lag_on_a_cubic() -> None:
    t = np.arange(1000) * TS
    j = 4.0e4
    y = 5.0 + j * t**3 / 6.0
    _, _, a = make_estimator("rts").batch(time_ns(len(t)), y)
    mid = slice(300, 700)
    np.testing.assert_allclose(a[mid], j * t[mid], rtol=1e-6)  # a causal filter would lag
