"""``diff``: second-order backward finite difference (the published baseline)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from loadcomp.processing.estimators.base import Estimate, Estimator, FloatArray


class Diff(Estimator):
    r"""Backward finite differences of the raw position samples.

    Model: none (numerical differentiation). Equations, with Ts the sample period (s)::

        p(k) = y(k)                                         [mm]
        v(k) = (y(k) − y(k−1)) / Ts                         [mm/s]
        a(k) = (y(k) − 2·y(k−1) + y(k−2)) / Ts²             [mm/s²]

    a(k) is exact for a quadratic and equals the true acceleration at k−1 for a cubic, so the
    acceleration lags by **1 sample** at every frequency (``delay_samples = 1``); the velocity
    lags by ½ sample. Noise gain on a: √6/Ts² (σ_a = √6·σ_y/Ts²).

    Warm-up: sample 0 returns (y, 0, 0), sample 1 returns (y, v, 0) (``warmup_samples = 2``).
    """

    name: ClassVar[str] = "diff"
    warmup_samples: ClassVar[int] = 2
    __slots__ = ("_inv_ts", "_inv_ts2", "_n", "_y1", "_y2")

    def __init__(self, ts_s: float = 0.004) -> None:
        super().__init__(ts_s)
        self._inv_ts = 1.0 / self.ts_s
        self._inv_ts2 = 1.0 / (self.ts_s * self.ts_s)
        self.reset()

    @property
    def delay_samples(self) -> float:
        return 1.0

    def reset(self) -> None:
        self._n = 0
        self._y1 = 0.0
        self._y2 = 0.0

    def update(self, t_ns: int, y_mm: float) -> Estimate:
        y1 = self._y1
        n = self._n
        if n >= 2:
            a = (y_mm - 2.0 * y1 + self._y2) * self._inv_ts2
            v = (y_mm - y1) * self._inv_ts
        elif n == 1:
            a = 0.0
            v = (y_mm - y1) * self._inv_ts
            self._n = 2
        else:
            a = 0.0
            v = 0.0
            self._n = 1
        self._y2 = y1
        self._y1 = y_mm
        return y_mm, v, a

    def batch(
        self, t_ns: NDArray[np.int64], y_mm: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        y = np.asarray(y_mm, dtype=float)
        v = np.zeros_like(y)
        a = np.zeros_like(y)
        v[1:] = (y[1:] - y[:-1]) * self._inv_ts
        a[2:] = (y[2:] - 2.0 * y[1:-1] + y[:-2]) * self._inv_ts2
        self.reset()
        return y.copy(), v, a
