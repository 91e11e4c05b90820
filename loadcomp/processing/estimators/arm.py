r"""``arm``: the tool's acceleration through the identified arm mode (model-based, causal).

The EGM pose is the motor side; the tool hangs behind the arm's flexibility (gear, link, wrist),
whose dominant mode — identified on the cell (:func:`loadcomp.calibration.identify.fit_arm_mode`)
— low-passes the motor side's motion: where the planner limits the stroke, the motor side's
acceleration peaks at the bottom and the tool's does not follow. Model (the study's §6.2.2:
compliance and dynamic error between encoder and tool), z the tool, y the compliance-corrected
pose (z_enc + δ(F), the static deflection under the measured contact force), mm, up positive::

    z̈ = ω²·(y − z) + 2ζω·(ẏ − ż),       ω = 2π·f_hz  (1/s), ζ = zeta

y is taken as linear between samples (first-order hold: ẏ = (y(k) − y(k−1))/Ts over the step),
which makes the discretisation exact: with the augmented state (z, ż, y, ẏ) and its matrix
exponential over Ts, x(k) = Φ·x(k−1) + Γ·(y(k−1), ẏ(k)). Output at sample k, mm/s²::

    a(k) = ω²·(y(k) − z(k)) + 2ζω·(ẏ(k) − ż(k))

— the model's tool acceleration at the pose's own time (``delay_samples`` 0: the lag of the
tool behind the motor is physics, in the model, not an estimator lag). Noise: a takes y only
through the mode (low-pass at f) and through 2ζω·ẏ, far below the second difference's
√6·σ/Ts². ``f_hz`` None: a rigid arm (a = the second difference, for comparison). Start: z = y,
ż = 0 at the first sample (the arm at rest).
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from loadcomp.processing.estimators.base import Estimate, Estimator, FloatArray


def _discrete(f_hz: float, zeta: float, ts_s: float) -> tuple[FloatArray, FloatArray]:
    """(Φ 2×2, Γ 2×2) of the module docstring's recursion."""
    from scipy.linalg import expm

    w = 2.0 * math.pi * f_hz
    m = np.array([[0.0, 1.0, 0.0, 0.0],
                  [-w * w, -2.0 * zeta * w, w * w, 2.0 * zeta * w],
                  [0.0, 0.0, 0.0, 1.0],
                  [0.0, 0.0, 0.0, 0.0]])
    e = expm(m * ts_s)
    return e[:2, :2].copy(), e[:2, 2:].copy()


class ArmModel(Estimator):
    r"""The tool behind the arm's identified mode (``f_hz``, ``zeta``: the cell's calibration).

    Model: z̈ = ω²·(y − z) + 2ζω·(ẏ − ż) with y the compliance-corrected pose (mm), discretised
    exactly with y linear between samples (module docstring); output
    a(k) = ω²·(y(k) − z(k)) + 2ζω·(ẏ(k) − ż(k)) mm/s², p = z, v = ż. Latency: none of its own
    (``delay_samples`` 0; the tool's lag behind the motor is in the model).
    """

    name: ClassVar[str] = "arm"
    __slots__ = ("_g", "_init", "_phi", "_w2", "_y", "_z", "_zd", "_zw", "f_hz", "zeta")

    def __init__(self, ts_s: float = 0.004, f_hz: float = 8.0, zeta: float = 0.2) -> None:
        super().__init__(ts_s)
        if f_hz <= 0 or zeta <= 0:
            raise ValueError(f"f_hz and zeta must be > 0, got {f_hz}, {zeta}")
        self.f_hz = float(f_hz)
        self.zeta = float(zeta)
        phi, gam = _discrete(self.f_hz, self.zeta, self.ts_s)
        self._phi = tuple(float(v) for v in phi.ravel())
        self._g = tuple(float(v) for v in gam.ravel())
        w = 2.0 * math.pi * self.f_hz
        self._w2 = w * w
        self._zw = 2.0 * self.zeta * w
        self.reset()

    @property
    def delay_samples(self) -> float:
        return 0.0

    def reset(self) -> None:
        self._init = False
        self._y = 0.0
        self._z = 0.0
        self._zd = 0.0

    def update(self, t_ns: int, y_mm: float) -> Estimate:
        if not self._init:
            self._init = True
            self._y = self._z = y_mm
            self._zd = 0.0
            return y_mm, 0.0, 0.0
        p00, p01, p10, p11 = self._phi
        g00, g01, g10, g11 = self._g
        s = (y_mm - self._y) / self.ts_s
        z, zd, y0 = self._z, self._zd, self._y
        z1 = p00 * z + p01 * zd + g00 * y0 + g01 * s
        zd1 = p10 * z + p11 * zd + g10 * y0 + g11 * s
        self._z, self._zd, self._y = z1, zd1, y_mm
        return z1, zd1, self._w2 * (y_mm - z1) + self._zw * (s - zd1)

    def batch(
        self, t_ns: NDArray[np.int64], y_mm: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """:meth:`update`'s recursion over whole arrays in modal form (relative to the first
        sample: the model is translation-invariant); the loop where the mode is critically
        damped (ζ = 1: a repeated pole, no modal form)."""
        from loadcomp.processing.estimators._lti import ModalRunner

        y = np.asarray(y_mm, dtype=np.float64)
        if len(y) < 2:
            return super().batch(t_ns, y)
        try:
            runner = ModalRunner(np.array(self._phi).reshape(2, 2),
                                 np.array(self._g).reshape(2, 2), np.eye(2))
        except ValueError:
            return super().batch(t_ns, y)
        self.reset()
        y0 = float(y[0])
        s = np.diff(y) / self.ts_s
        z, zd = runner.run_rows(np.zeros(2), np.vstack((y[:-1] - y0, s)))
        p = np.concatenate(([0.0], z)) + y0
        v = np.concatenate(([0.0], zd))
        a = np.concatenate(([0.0], self._w2 * (y[1:] - y0 - z) + self._zw * (s - zd)))
        return p, v, a


def arm_acceleration(y_mm: FloatArray, ts_s: float, f_hz: float | None,
                     zeta: float) -> NDArray[np.float64]:
    """The ``arm`` estimate a (mm/s²) over whole pose arrays (``f_hz`` None: rigid arm, the
    second difference)."""
    y = np.asarray(y_mm, dtype=np.float64)
    if f_hz is None:
        a = np.zeros_like(y)
        a[2:] = (y[2:] - 2.0 * y[1:-1] + y[:-2]) / (ts_s * ts_s)
        return a
    t = np.zeros(len(y), dtype=np.int64)
    return ArmModel(ts_s, f_hz, zeta).batch(t, y)[2]


__all__ = ["ArmModel", "arm_acceleration"]
