"""``harmonic_kf``: Kalman filter on the periodic compression motion (trajectory-aware)."""

from __future__ import annotations

import math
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
from loadcomp.processing.estimators.harmonic import check_harmonics


class HarmonicKalman(Estimator):
    r"""Steady-state Kalman filter whose model is the commanded periodic motion.

    The compression x(t) = −(d/4)(1 − cos ωt)² = −3d/8 + (d/2)·cos ωt − (d/8)·cos 2ωt
    (ω = 2π·rate/60) is a bias plus harmonics 1 and 2. Model, H = ``n_harmonics``,
    state x = [b, c1, s1, …, cH, sH] (mm), φ_h = h·ω·Ts::

        b(k)   = b(k−1) + w_b                           (slow offset, random walk σ_b)
        [c_h]    [cos φ_h  −sin φ_h] [c_h]
        [s_h] =  [sin φ_h   cos φ_h] [s_h](k−1) + w_h   (rotating phasor of harmonic h, σ_h)
        y(k)   = b + Σ_h c_h + noise (σ_y)

    Estimates::

        p = b + Σ c_h                [mm]
        v = −Σ h·ω·s_h               [mm/s]
        a = −Σ (h·ω)²·c_h            [mm/s²]

    Steady-state gain K from the DARE (scipy ``solve_discrete_are``), so the filter is the LTI
    recursion x(k) = (I − K C) F x(k−1) + K y(k), run in modal form (per mode one complex
    multiply-add; streaming and batch use the same modes). Start: b = y(0), phasors 0.

    Because the model's poles lie on the unit circle at the harmonics, a steady motion at the
    commanded rate is tracked with no lag and no amplitude error (internal model principle):
    ``delay_samples`` (phase delay of â at the fundamental) is ≈ 0, and once locked the
    error is tiny (< 1 mm/s² RMS at 80 dB). The price is the lock-in: the start of a
    compression series is a step of the phasors (0 → d/2, −d/8) that the filter's exponential
    memory takes several compressions to follow (RMSE 250–850 mm/s² over the study's 30
    compressions, worse than ``harmonic``'s finite window). ``q_harm_mm`` / ``q_bias_mm`` /
    ``sigma_y_mm`` set the bandwidth (only their ratios matter); defaults 0.002 / 0.005 /
    0.005 mm were the best of a grid on the study at 80 dB. Anything outside the model (other
    frequencies) is attenuated, not tracked. ``rate_cpm`` must be the commanded rate.
    """

    name: ClassVar[str] = "harmonic_kf"
    warmup_samples: ClassVar[int] = 1
    __slots__ = (
        "_cout",
        "_init",
        "_lam",
        "_runner",
        "_win",
        "_y0",
        "_z",
        "n_harmonics",
        "q_bias_mm",
        "q_harm_mm",
        "rate_cpm",
        "sigma_y_mm",
    )

    def __init__(
        self,
        ts_s: float = 0.004,
        rate_cpm: float = 100.0,
        n_harmonics: int = 2,
        q_harm_mm: float = 0.002,
        q_bias_mm: float = 0.005,
        sigma_y_mm: float = 0.005,
    ) -> None:
        super().__init__(ts_s)
        n_harmonics = check_harmonics(rate_cpm, n_harmonics, self.ts_s)
        require_positive(q_harm_mm=q_harm_mm, q_bias_mm=q_bias_mm, sigma_y_mm=sigma_y_mm)
        self.rate_cpm = float(rate_cpm)
        self.n_harmonics = n_harmonics
        self.q_harm_mm = float(q_harm_mm)
        self.q_bias_mm = float(q_bias_mm)
        self.sigma_y_mm = float(sigma_y_mm)
        phi, k, cout = self._filter()
        self._runner = ModalRunner(phi, k, cout)
        self._lam, self._win, self._cout = self._runner.modes()
        self.reset()

    def model(self) -> tuple[FloatArray, FloatArray, FloatArray, float, FloatArray]:
        """(F, C, Q, R, C_out): transition, measurement row, noises, and the [p, v, a] rows."""
        hmax = self.n_harmonics
        n = 1 + 2 * hmax
        w = 2.0 * math.pi * self.rate_cpm / 60.0
        f = np.zeros((n, n))
        f[0, 0] = 1.0
        cout = np.zeros((3, n))
        cout[0, 0] = 1.0
        for h in range(1, hmax + 1):
            i = 2 * h - 1
            ph = h * w * self.ts_s
            f[i : i + 2, i : i + 2] = [[math.cos(ph), -math.sin(ph)], [math.sin(ph), math.cos(ph)]]
            cout[0, i] = 1.0
            cout[1, i + 1] = -h * w
            cout[2, i] = -((h * w) ** 2)
        c = np.zeros((1, n))
        c[0, 0] = 1.0
        c[0, 1::2] = 1.0
        q = np.diag([self.q_bias_mm**2] + [self.q_harm_mm**2] * (2 * hmax))
        return f, c, q, self.sigma_y_mm**2, cout

    def _filter(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        f, c, q, r, cout = self.model()
        k, _ = steady_state_gain(f, c, q, r)
        phi = (np.eye(len(k)) - np.outer(k, c[0])) @ f
        return phi, k, cout

    @property
    def delay_samples(self) -> float:
        phi, k, cout = self._filter()
        f0 = self.rate_cpm / 60.0
        return state_delay_samples(phi, k, self.ts_s, f0, cout[2])

    def reset(self) -> None:
        self._init = False
        self._y0 = 0.0
        self._z = [0j] * len(self._lam)

    def update(self, t_ns: int, y_mm: float) -> Estimate:
        if not self._init:
            self._init = True
            self._y0 = y_mm
            return y_mm, 0.0, 0.0
        u = y_mm - self._y0  # translation: b absorbs y0, so run on y − y0 from zero
        z = self._z
        cp, cv, ca = self._cout
        p = v = a = 0j
        for i, lam in enumerate(self._lam):
            zi = lam * z[i] + self._win[i] * u
            z[i] = zi
            p += cp[i] * zi
            v += cv[i] * zi
            a += ca[i] * zi
        return p.real + self._y0, v.real, a.real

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
        out[:, 1:] = self._runner.run_rows(np.zeros(self._runner.n_states), y[1:] - y0)
        out[0] += y0
        return out[0], out[1], out[2]
