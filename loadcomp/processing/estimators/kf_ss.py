"""``kf_ss``: constant-acceleration Kalman filter with the steady-state (DARE) gain."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from loadcomp.processing.estimators._lti import (
    ModalRunner,
    state_delay_samples,
    steady_state_gain,
)
from loadcomp.processing.estimators.base import (
    Estimate,
    Estimator,
    FloatArray,
    require_positive,
)
from loadcomp.processing.estimators.kf import ca_model, closed_loop


class SteadyStateKalmanCA(Estimator):
    r"""The ``kf`` model with its constant steady-state gain (a fixed-gain α-β-γ filter).

    Same model as :class:`~loadcomp.processing.estimators.kf.KalmanFilterCA` (A, C, Q = G·Gᵀ·σw²,
    R = Δy²/12, σw = Ts·j_max/K_sigma). The gain is the limit of the time-varying one, from the
    discrete algebraic Riccati equation for the prior covariance P⁻::

        P⁻ = A P⁻ Aᵀ − A P⁻ Cᵀ (C P⁻ Cᵀ + R)⁻¹ C P⁻ Aᵀ + Q      (scipy solve_discrete_are)
        K  = P⁻ Cᵀ (C P⁻ Cᵀ + R)⁻¹
        x(k) = A x(k−1) + K·(y(k) − C A x(k−1))   ⇔   x(k) = (I − K C) A x(k−1) + K y(k)

    x(0) = [y(0), 0, 0]. No covariance is propagated: per sample 3 predictions and 3 corrections.
    With the published defaults it equals ``kf`` once ``kf``'s gain has converged (≈ 170 samples,
    0.7 s), so only the start-up transient differs. ``delay_samples``: phase delay of â at 2.5 Hz
    (≈ 10.6 samples with the published, low-bandwidth tuning; raise ``j_max_mm_s3`` for less lag
    and more noise).
    """

    name: ClassVar[str] = "kf_ss"
    warmup_samples: ClassVar[int] = 1
    __slots__ = (
        "_a",
        "_h",
        "_init",
        "_k0",
        "_k1",
        "_k2",
        "_p",
        "_v",
        "dy_mm",
        "gain",
        "j_max_mm_s3",
        "k_sigma",
    )

    def __init__(
        self,
        ts_s: float = 0.004,
        j_max_mm_s3: float = 17000.0,
        k_sigma: float = 3.0,
        dy_mm: float = 0.2,
    ) -> None:
        super().__init__(ts_s)
        require_positive(j_max_mm_s3=j_max_mm_s3, k_sigma=k_sigma, dy_mm=dy_mm)
        self.j_max_mm_s3 = float(j_max_mm_s3)
        self.k_sigma = float(k_sigma)
        self.dy_mm = float(dy_mm)
        a, c, q, r = ca_model(self.ts_s, self.j_max_mm_s3, self.k_sigma, self.dy_mm)
        k, _ = steady_state_gain(a, c, q, r)
        self.gain = (float(k[0]), float(k[1]), float(k[2]))
        self._k0, self._k1, self._k2 = self.gain
        self._h = self.ts_s * self.ts_s / 2.0
        self.reset()

    def closed_loop(self) -> tuple[FloatArray, FloatArray]:
        """(Φ, K) of the LTI recursion x(k) = Φ x(k−1) + K y(k), Φ = (I − K C) A."""
        return closed_loop(ca_model(self.ts_s, self.j_max_mm_s3, self.k_sigma, self.dy_mm)[0],
                           self.gain)

    @property
    def delay_samples(self) -> float:
        return state_delay_samples(*self.closed_loop(), self.ts_s)

    def reset(self) -> None:
        self._init = False
        self._p = 0.0
        self._v = 0.0
        self._a = 0.0

    def update(self, t_ns: int, y_mm: float) -> Estimate:
        if not self._init:
            self._init = True
            self._p = y_mm
            self._v = 0.0
            self._a = 0.0
            return y_mm, 0.0, 0.0
        ts = self.ts_s
        v = self._v
        a = self._a
        pp = self._p + ts * v + self._h * a  # x⁻ = A x
        vp = v + ts * a
        e = y_mm - pp
        self._p = p = pp + self._k0 * e
        self._v = v = vp + self._k1 * e
        self._a = a = a + self._k2 * e
        return p, v, a

    def batch(
        self, t_ns: NDArray[np.int64], y_mm: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        self.reset()
        y = np.asarray(y_mm, dtype=float)
        n = len(y)
        out = np.zeros((3, n))  # rows p, v, a
        if n == 0:
            return out[0], out[1], out[2]
        y0 = float(y[0])
        phi, k = self.closed_loop()
        out[:, 1:] = ModalRunner(phi, k, np.eye(3)).run_rows(np.zeros(3), y[1:] - y0)
        out[0] += y0
        return out[0], out[1], out[2]
