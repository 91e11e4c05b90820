"""``fcfe``: fast curve-fitting estimator, 4th-order polynomial through 5 samples (published)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from loadcomp.processing.estimators._lti import DELAY_REF_HZ, fir_response, phase_delay_samples
from loadcomp.processing.estimators.base import Estimate, Estimator, FloatArray

#: M = [i^j], i, j = 1..4: rows are the samples t = i·Ts, columns the powers.
FCFE_MATRIX = np.array([[float(i**j) for j in range(1, 5)] for i in range(1, 5)])
#: Its precomputed inverse (the published method solves with this, not per sample).
FCFE_INVERSE = np.linalg.inv(FCFE_MATRIX)


def fcfe_weights() -> tuple[FloatArray, FloatArray]:
    """Weights (dimensionless) mapping Δx = [x1−x0, …, x4−x0] to Ts·v and Ts²·a at t = 4·Ts.

    With a' = M⁻¹·Δx (a'_j = a_j·Ts^j), the derivatives of
    Δx(t) = a1·t + a2·t² + a3·t³ + a4·t⁴ at t = 4·Ts are
    v = (a'1 + 8·a'2 + 48·a'3 + 256·a'4)/Ts and a = (2·a'2 + 24·a'3 + 192·a'4)/Ts²,
    so the weights are [1, 8, 48, 256]·M⁻¹ and [0, 2, 24, 192]·M⁻¹.
    """
    wv = np.array([1.0, 8.0, 48.0, 256.0]) @ FCFE_INVERSE
    wa = np.array([0.0, 2.0, 24.0, 192.0]) @ FCFE_INVERSE
    return wv, wa


class FastCurveFitting(Estimator):
    r"""Exact 4th-order polynomial fit through the current and the 4 previous samples.

    Model: x(t) = x0 + a1·t + a2·t² + a3·t³ + a4·t⁴ over the last 5 samples, t = 0 at the oldest
    sample x0 = y(k−4), so x_i = y(k−4+i), Δx_i = x_i − x0 (mm), i = 1..4::

        [a1·Ts, a2·Ts², a3·Ts³, a4·Ts⁴]ᵀ = M⁻¹ · [Δx1, Δx2, Δx3, Δx4]ᵀ,   M = [i^j] (i, j = 1..4)
        p(k) = x0 + Σ a_j·(4Ts)^j = y(k)                                              [mm]
        v(k) = Σ j·a_j·(4Ts)^(j−1)                                                     [mm/s]
        a(k) = 2·a2 + 6·a3·(4Ts) + 12·a4·(4Ts)²                                        [mm/s²]

    M⁻¹ is precomputed and folded with the derivative rows into 4 weights per output
    (:func:`fcfe_weights`), so an update is 4 multiply-adds. Exact for polynomials up to degree 4,
    hence no lag at low frequency (``delay_samples`` ≈ 0: the phase delay at 2.5 Hz), at the price
    of a large noise gain (σ_a = 14.0·σ_y/Ts², diff's is √6 = 2.45).

    Warm-up: until 5 samples are in, returns (y, 0, 0) (``warmup_samples = 4``).
    """

    name: ClassVar[str] = "fcfe"
    warmup_samples: ClassVar[int] = 4
    __slots__ = ("_a1", "_a2", "_a3", "_a4", "_n", "_v1", "_v2", "_v3", "_v4", "_x")

    def __init__(self, ts_s: float = 0.004) -> None:
        super().__init__(ts_s)
        wv, wa = fcfe_weights()
        inv_ts = 1.0 / self.ts_s
        inv_ts2 = inv_ts * inv_ts
        self._v1, self._v2, self._v3, self._v4 = (float(w) * inv_ts for w in wv)
        self._a1, self._a2, self._a3, self._a4 = (float(w) * inv_ts2 for w in wa)
        self.reset()

    def coefficients(self) -> tuple[FloatArray, FloatArray]:
        """FIR taps (newest first) of v and a on [y(k), y(k−1), …, y(k−4)]."""
        wv = np.array([self._v4, self._v3, self._v2, self._v1])
        wa = np.array([self._a4, self._a3, self._a2, self._a1])
        return np.append(wv, -wv.sum()), np.append(wa, -wa.sum())

    @property
    def delay_samples(self) -> float:
        _, ca = self.coefficients()
        return phase_delay_samples(
            fir_response(ca, DELAY_REF_HZ, self.ts_s), DELAY_REF_HZ, self.ts_s
        )

    def reset(self) -> None:
        self._n = 0
        self._x: list[float] = [0.0, 0.0, 0.0, 0.0]  # y(k−4), y(k−3), y(k−2), y(k−1)

    def update(self, t_ns: int, y_mm: float) -> Estimate:
        x = self._x
        x0, x1, x2, x3 = x
        x[0] = x1
        x[1] = x2
        x[2] = x3
        x[3] = y_mm
        if self._n < 4:
            self._n += 1
            return y_mm, 0.0, 0.0
        d1 = x1 - x0
        d2 = x2 - x0
        d3 = x3 - x0
        d4 = y_mm - x0
        v = self._v1 * d1 + self._v2 * d2 + self._v3 * d3 + self._v4 * d4
        a = self._a1 * d1 + self._a2 * d2 + self._a3 * d3 + self._a4 * d4
        return y_mm, v, a

    def batch(
        self, t_ns: NDArray[np.int64], y_mm: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        self.reset()
        y = np.asarray(y_mm, dtype=float)
        v = np.zeros_like(y)
        a = np.zeros_like(y)
        if len(y) > 4:
            x0 = y[:-4]
            d1 = y[1:-3] - x0
            d2 = y[2:-2] - x0
            d3 = y[3:-1] - x0
            d4 = y[4:] - x0
            v[4:] = self._v1 * d1 + self._v2 * d2 + self._v3 * d3 + self._v4 * d4
            a[4:] = self._a1 * d1 + self._a2 * d2 + self._a3 * d3 + self._a4 * d4
        return y.copy(), v, a
