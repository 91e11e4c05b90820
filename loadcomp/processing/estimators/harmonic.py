"""``harmonic``: sliding least-squares fit of the compression harmonics (trajectory-aware)."""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from loadcomp.processing.estimators._fir import FirEstimator
from loadcomp.processing.estimators._lti import fir_response, phase_delay_samples
from loadcomp.processing.estimators.base import FloatArray


def check_harmonics(rate_cpm: float, n_harmonics: int, ts_s: float) -> int:
    """The number of harmonics as an int, after checking the commanded rate (cpm, > 0) and
    that harmonic ``n_harmonics`` (≥ 1) stays below the Nyquist frequency of ``ts_s``."""
    n = int(n_harmonics)
    if rate_cpm <= 0:
        raise ValueError(f"rate_cpm must be > 0, got {rate_cpm}")
    if n < 1:
        raise ValueError(f"n_harmonics must be >= 1, got {n}")
    if n * rate_cpm / 60.0 >= 0.5 / ts_s:
        raise ValueError("the highest harmonic must stay below the Nyquist frequency")
    return n


def harmonic_taps(
    ts_s: float, rate_cpm: float, n_harmonics: int, window: int, lag: int
) -> FloatArray:
    """FIR taps (3, N) of [p, v, a] by sample age n = 0 … N−1 (newest first).

    Basis in window time τ_n = (L − n)·Ts: 1, cos(hωτ), sin(hωτ), h = 1 … H, design matrix X;
    θ = X⁺·y; p = θ0 + Σ θ_ch, v = Σ hω·θ_sh, a = −Σ (hω)²·θ_ch (the fit and its derivatives
    at τ = 0), so taps = D·X⁺ with D those three rows.
    """
    w = 2.0 * math.pi * rate_cpm / 60.0
    tau = (lag - np.arange(window)) * ts_s
    cols = [np.ones(window)]
    dp = [1.0]
    dv = [0.0]
    da = [0.0]
    for h in range(1, n_harmonics + 1):
        cols += [np.cos(h * w * tau), np.sin(h * w * tau)]
        dp += [1.0, 0.0]
        dv += [0.0, h * w]
        da += [-((h * w) ** 2), 0.0]
    pinv = np.linalg.pinv(np.column_stack(cols))
    return np.asarray(np.array([dp, dv, da]) @ pinv, dtype=float)


class HarmonicFit(FirEstimator):
    r"""Least-squares fit of a bias plus the first H harmonics of the commanded rate over the
    last N samples, evaluated at the newest one (or ``lag`` samples back).

    The compression x(t) = −(d/4)(1 − cos ωt)² = −3d/8 + (d/2)·cos ωt − (d/8)·cos 2ωt
    (ω = 2π·rate/60) lies exactly in span{1, cos ωt, sin ωt, cos 2ωt, sin 2ωt}: the model for
    H = ``n_harmonics`` = 2. Over the window, sample age n = 0 … N−1, τ_n = (L − n)·Ts::

        y(k−n) ≈ θ0 + Σ_h θ_ch·cos(hωτ_n) + θ_sh·sin(hωτ_n)       (least squares, θ = X⁺·y)
        p(k) = θ0 + Σ_h θ_ch             [mm]
        v(k) = Σ_h hω·θ_sh               [mm/s]
        a(k) = −Σ_h (hω)²·θ_ch           [mm/s²]

    i.e. three FIR filters (:func:`harmonic_taps`). A motion at the commanded rate is estimated
    with **no lag and no amplitude error** (``delay_samples``: phase delay of a at the
    fundamental, ≈ 0 for L = 0, L in general); the noise gain falls with N; a change (the start,
    a stop) is forgotten after N samples, unlike the exponential memory of a Kalman filter on the
    same model (``harmonic_kf``). With 5 parameters over 0.12 s (N = 30) it also behaves like a
    local quartic fit, so a rate 5 % off the commanded one costs < 1 % of the peak acceleration
    (10 % off: 2 %). Defaults N = 30,
    H = 2, L = 0 (chosen on the study at 100/80/60 dB: shorter windows are noisier, longer ones
    take longer to forget the start of the motion). ``rate_cpm`` must be the commanded rate
    (the study passes each case's rate).

    Streaming and batch: :class:`~loadcomp.processing.estimators._fir.FirEstimator`.
    Warm-up: (y, 0, 0) until N samples are in (``warmup_samples = N − 1``).
    """

    name: ClassVar[str] = "harmonic"
    __slots__ = ("lag", "n_harmonics", "rate_cpm", "window")

    def __init__(
        self,
        ts_s: float = 0.004,
        rate_cpm: float = 100.0,
        n_harmonics: int = 2,
        window: int = 30,
        lag: int = 0,
    ) -> None:
        super().__init__(ts_s)
        n_harmonics = check_harmonics(rate_cpm, n_harmonics, self.ts_s)
        window = int(window)
        lag = int(lag)
        if window < 2 * n_harmonics + 2:
            raise ValueError(f"window must be >= 2·n_harmonics + 2 = {2 * n_harmonics + 2}")
        if not 0 <= lag < window:
            raise ValueError(f"lag must be in [0, window − 1 = {window - 1}], got {lag}")
        self.rate_cpm = float(rate_cpm)
        self.n_harmonics = n_harmonics
        self.window = window
        self.lag = lag
        self._set_taps(harmonic_taps(self.ts_s, self.rate_cpm, n_harmonics, window, lag))
        self.reset()

    @property
    def delay_samples(self) -> float:
        f0 = self.rate_cpm / 60.0
        return phase_delay_samples(fir_response(self._taps[2], f0, self.ts_s), f0, self.ts_s)
