"""``ldd``: linear tracking double differentiator, Euler-discretised (published)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from loadcomp.processing.estimators._lti import ModalRunner, state_delay_samples
from loadcomp.processing.estimators.base import (
    Estimate,
    Estimator,
    FloatArray,
    require_positive,
)


class LinearDoubleDifferentiator(Estimator):
    r"""Third-order linear tracking differentiator (high-gain observer) with Euler steps.

    Continuous model: p̂' = v̂, v̂' = â, â' = −β1·R³·(p̂ − y) − β2·R²·v̂ − β3·R·â, i.e. a
    third-order low-pass with characteristic polynomial s³ + β3·R·s² + β2·R²·s + β1·R³.
    Euler-discretised with period Ts (s), ε(k) = p̂(k) − y(k) [mm]::

        p̂(k+1) = p̂(k) + Ts·v̂(k)                                       [mm]
        v̂(k+1) = v̂(k) + Ts·â(k)                                       [mm/s]
        â(k+1) = â(k) + Ts·(−β1·R³·ε(k) − β2·R²·v̂(k) − β3·R·â(k))     [mm/s²]

    ``update`` takes y(k) and returns the state computed from ε(k), (p̂(k+1), v̂(k+1), â(k+1)).
    p̂(0) is the first sample, v̂ = â = 0. Defaults β1 = 3, β2 = 4, β3 = 3, R = 75 (1/s).

    As a matrix recursion s(k+1) = F·s(k) + G·y(k) with
    F = [[1, Ts, 0], [0, 1, Ts], [−Ts·β1R³, −Ts·β2R², 1 − Ts·β3R]], G = [0, 0, Ts·β1R³]ᵀ; batch
    runs it in modal form. Latency: ``delay_samples`` is the phase delay of â at 2.5 Hz:
    2.47 samples with the defaults (2.44 at DC, 2.51 at 4 Hz; the continuous filter's DC group
    delay β2/(β1·R) = 4.4 samples, less the sample the output runs ahead, less Euler's phase
    advance). â converges to the exact acceleration of a quadratic (unit DC gain).
    """

    name: ClassVar[str] = "ldd"
    warmup_samples: ClassVar[int] = 1
    __slots__ = ("_a", "_c1", "_c2", "_c3", "_init", "_p", "_v", "b1", "b2", "b3", "r")

    def __init__(
        self,
        ts_s: float = 0.004,
        beta1: float = 3.0,
        beta2: float = 4.0,
        beta3: float = 3.0,
        r: float = 75.0,
    ) -> None:
        super().__init__(ts_s)
        require_positive(r=r)
        self.b1 = float(beta1)
        self.b2 = float(beta2)
        self.b3 = float(beta3)
        self.r = float(r)
        ts = self.ts_s
        self._c1 = ts * self.b1 * self.r**3  # Ts·β1·R³
        self._c2 = ts * self.b2 * self.r**2  # Ts·β2·R²
        self._c3 = ts * self.b3 * self.r  # Ts·β3·R
        self.reset()

    def _matrices(self) -> tuple[FloatArray, FloatArray]:
        ts = self.ts_s
        f = np.array([[1.0, ts, 0.0], [0.0, 1.0, ts], [-self._c1, -self._c2, 1.0 - self._c3]])
        g = np.array([0.0, 0.0, self._c1])
        return f, g

    @property
    def delay_samples(self) -> float:
        return state_delay_samples(*self._matrices(), self.ts_s)

    def reset(self) -> None:
        self._init = False
        self._p = 0.0
        self._v = 0.0
        self._a = 0.0

    def update(self, t_ns: int, y_mm: float) -> Estimate:
        if not self._init:
            self._p = y_mm
            self._init = True
        p = self._p
        v = self._v
        a = self._a
        ts = self.ts_s
        e = p - y_mm  # ε(k) = p̂(k) − y(k)
        self._p = p = p + ts * v
        self._a = a2 = a - self._c1 * e - self._c2 * v - self._c3 * a
        self._v = v = v + ts * a
        return p, v, a2

    def batch(
        self, t_ns: NDArray[np.int64], y_mm: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        self.reset()
        y = np.asarray(y_mm, dtype=float)
        if len(y) == 0:
            return y.copy(), y.copy(), y.copy()
        f, g = self._matrices()
        y0 = float(y[0])
        # translation invariance: run on y − y0 (better conditioned), add y0 back to p
        out = ModalRunner(f, g, np.eye(3)).run_rows(np.zeros(3), y - y0)
        out[0] += y0
        return out[0], out[1], out[2]
