"""``harmonic``: sliding-window least-squares fit of the compression harmonics (trajectory-aware)."""

from __future__ import annotations

import cmath
import math
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from loadcomp.estimators._lti import fir_response, phase_delay_samples
from loadcomp.estimators.base import Estimate, Estimator, FloatArray

#: Streaming recomputes its sliding sums exactly from the window this often (samples), so the
#: rounding of the recursion cannot accumulate over a long stream.
RESYNC_SAMPLES = 4096


def harmonic_taps(
    ts_s: float, rate_cpm: float, n_harmonics: int, window: int, lag: int
) -> tuple[FloatArray, FloatArray]:
    """FIR taps (by sample age n = 0 … N−1, newest first) of [p, v, a], shape (3, N), and the
    least-squares design matrix X (N, 1 + 2H).

    Basis in window time τ_n = (L − n)·Ts: 1, cos(hωτ), sin(hωτ), h = 1 … H; θ = X⁺·y;
    p = θ0 + Σ θ_ch, v = Σ hω·θ_sh, a = −Σ (hω)²·θ_ch (the fit and its derivatives at τ = 0).
    """
    w = 2.0 * math.pi * rate_cpm / 60.0
    n = np.arange(window)
    tau = (lag - n) * ts_s
    cols = [np.ones(window)]
    dp = [1.0]
    dv = [0.0]
    da = [0.0]
    for h in range(1, n_harmonics + 1):
        cols += [np.cos(h * w * tau), np.sin(h * w * tau)]
        dp += [1.0, 0.0]
        dv += [0.0, h * w]
        da += [-((h * w) ** 2), 0.0]
    x = np.column_stack(cols)
    pinv = np.linalg.pinv(x)
    return np.array([dp, dv, da]) @ pinv, x


class HarmonicFit(Estimator):
    r"""Least-squares fit of a bias plus the first H harmonics of the commanded rate, over the last
    N samples, evaluated at the newest one (or ``lag`` samples back).

    The compression x(t) = −(d/4)(1 − cos ωt)² = −3d/8 + (d/2)·cos ωt − (d/8)·cos 2ωt
    (ω = 2π·rate/60) lies exactly in span{1, cos ωt, sin ωt, cos 2ωt, sin 2ωt}: the model, for
    H = ``n_harmonics`` = 2. Over the window, with sample age n = 0 … N−1 and τ_n = (L − n)·Ts::

        y(k−n) ≈ θ0 + Σ_h θ_ch·cos(hωτ_n) + θ_sh·sin(hωτ_n)        (least squares, θ = X⁺ y)
        p(k) = θ0 + Σ_h θ_ch             [mm]
        v(k) = Σ_h hω·θ_sh               [mm/s]
        a(k) = −Σ_h (hω)²·θ_ch           [mm/s²]

    i.e. three FIR filters (taps :func:`harmonic_taps`). Any motion at the commanded rate is
    estimated with **no lag and no amplitude error** (``delay_samples`` ≈ 0 at the fundamental
    with L = 0; = L in general), the noise gain falls with N, and a change (the start, a stop)
    is forgotten after N samples, unlike a Kalman filter's exponential memory
    (``harmonic_kf``). With H + ½ of 5 parameters over 0.12 s (N = 30) it also behaves like a
    local quartic fit, so a rate a few % off the commanded one costs little (see the study).

    Streaming cost is O(H), not O(N): the taps are c_n = α + Re Σ_h γ_h·e^{jhωnTs}, so with
    the sliding sums (a sliding DFT at the harmonics)::

        S_0(k) = S_0(k−1) + y(k) − y(k−N)
        S_h(k) = y(k) + r_h·S_h(k−1) − r_h^N·y(k−N),    r_h = e^{jhωTs}
        o(k)   = α_o·S_0(k) + Re Σ_h γ_oh·S_h(k)

    recomputed exactly from the window every ``RESYNC_SAMPLES`` samples; ``batch`` convolves
    with the taps. Works on y − y(0) (the basis holds constants). Warm-up: (y, 0, 0) until N
    samples are in (``warmup_samples = N − 1``).
    """

    name: ClassVar[str] = "harmonic"
    __slots__ = (
        "_alpha",
        "_buf",
        "_gam",
        "_i",
        "_n",
        "_r",
        "_rn",
        "_s",
        "_s0",
        "_taps",
        "_y0",
        "lag",
        "n_harmonics",
        "rate_cpm",
        "window",
    )

    def __init__(
        self,
        ts_s: float = 0.004,
        rate_cpm: float = 100.0,
        n_harmonics: int = 2,
        window: int = 30,
        lag: int = 0,
    ) -> None:
        super().__init__(ts_s)
        n_harmonics = int(n_harmonics)
        window = int(window)
        lag = int(lag)
        if rate_cpm <= 0:
            raise ValueError(f"rate_cpm must be > 0, got {rate_cpm}")
        if n_harmonics < 1:
            raise ValueError(f"n_harmonics must be >= 1, got {n_harmonics}")
        if n_harmonics * rate_cpm / 60.0 >= 0.5 / self.ts_s:
            raise ValueError("the highest harmonic must stay below the Nyquist frequency")
        if window < 2 * n_harmonics + 2:
            raise ValueError(f"window must be >= 2·n_harmonics + 2 = {2 * n_harmonics + 2}")
        if not 0 <= lag < window:
            raise ValueError(f"lag must be in [0, window − 1 = {window - 1}], got {lag}")
        self.rate_cpm = float(rate_cpm)
        self.n_harmonics = n_harmonics
        self.window = window
        self.lag = lag
        taps, _ = harmonic_taps(self.ts_s, self.rate_cpm, n_harmonics, window, lag)
        self._taps = taps
        # taps as α + Re Σ γ_h e^{jhωnTs}: fit on the basis [1, cos hωnTs, sin hωnTs]
        w = 2.0 * math.pi * self.rate_cpm / 60.0
        n = np.arange(window)
        cols = [np.ones(window)]
        for h in range(1, n_harmonics + 1):
            cols += [np.cos(h * w * n * self.ts_s), np.sin(h * w * n * self.ts_s)]
        coef = np.linalg.lstsq(np.column_stack(cols), taps.T, rcond=None)[0]  # (1+2H, 3)
        # Re(γ e^{jφ}) = γr cos φ − γi sin φ  ⇒  γ = c_cos − j·c_sin
        self._alpha = tuple(float(coef[0, o]) for o in range(3))
        self._gam = tuple(
            tuple(complex(coef[2 * h - 1, o], -coef[2 * h, o]) for h in range(1, n_harmonics + 1))
            for o in range(3)
        )
        self._r = tuple(cmath.exp(1j * h * w * self.ts_s) for h in range(1, n_harmonics + 1))
        self._rn = tuple(
            cmath.exp(1j * h * w * self.ts_s * window) for h in range(1, n_harmonics + 1)
        )
        self.reset()

    @property
    def warmup_samples(self) -> int:
        return self.window - 1

    def coefficients(self) -> FloatArray:
        """FIR taps (3, N) of p, v, a by sample age (newest first)."""
        return self._taps.copy()

    @property
    def delay_samples(self) -> float:
        f0 = self.rate_cpm / 60.0
        h = fir_response(self._taps[2], f0, self.ts_s)
        return phase_delay_samples(h, f0, self.ts_s)

    def reset(self) -> None:
        self._buf = [0.0] * self.window
        self._i = 0
        self._n = 0
        self._y0 = 0.0
        self._s0 = 0.0
        self._s = [0j] * self.n_harmonics

    def _resync(self) -> None:
        """Recompute the sliding sums exactly from the window (newest at index i − 1)."""
        buf = self._buf
        m = self.window
        ages = [buf[(self._i - 1 - n) % m] for n in range(m)]
        self._s0 = math.fsum(ages)
        self._s = [sum(r**n * yv for n, yv in enumerate(ages)) for r in self._r]

    def update(self, t_ns: int, y_mm: float) -> Estimate:
        n = self._n
        if n == 0:
            self._y0 = y_mm
        u = y_mm - self._y0
        buf = self._buf
        i = self._i
        old = buf[i]
        buf[i] = u
        i += 1
        if i == self.window:
            i = 0
        self._i = i
        self._s0 = s0 = self._s0 + u - old
        s = self._s
        for h, r in enumerate(self._r):
            s[h] = u + r * s[h] - self._rn[h] * old
        self._n = n = n + 1
        if n % RESYNC_SAMPLES == 0:
            self._resync()
            s0 = self._s0
        if n < self.window:
            return y_mm, 0.0, 0.0
        ap, av, aa = self._alpha
        gp, gv, ga = self._gam
        p = ap * s0
        v = av * s0
        a = aa * s0
        for h, sh in enumerate(s):
            p += (gp[h] * sh).real
            v += (gv[h] * sh).real
            a += (ga[h] * sh).real
        return p + self._y0, v, a

    def batch(
        self, t_ns: NDArray[np.int64], y_mm: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        self.reset()
        y = np.asarray(y_mm, dtype=float)
        m = self.window
        p = y.copy()
        v = np.zeros_like(y)
        a = np.zeros_like(y)
        if len(y) >= m:
            y0 = float(y[0])
            u = y - y0
            p[m - 1 :] = np.convolve(u, self._taps[0], "valid") + y0
            v[m - 1 :] = np.convolve(u, self._taps[1], "valid")
            a[m - 1 :] = np.convolve(u, self._taps[2], "valid")
        return p, v, a
