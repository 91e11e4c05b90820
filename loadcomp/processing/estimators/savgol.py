"""``savgol``: causal Savitzky–Golay differentiator (least-squares polynomial over a window)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from loadcomp.processing.estimators._fir import FirEstimator
from loadcomp.processing.estimators._lti import DELAY_REF_HZ, fir_response, phase_delay_samples


class SavitzkyGolay(FirEstimator):
    r"""Least-squares polynomial of degree ``polyorder`` over the last ``window`` samples.

    Model: y(k−n) ≈ Σ_j c_j·(t(k−n) − t(k−L))^j for n = 0..N−1 (N = ``window``, L = ``lag``),
    fitted by least squares; the estimate is the fit and its derivatives at t(k−L)::

        p(k) = Σ_n h0[n]·y(k−n)    [mm]        h_d = savgol_coeffs(N, P, deriv=d, delta=Ts,
        v(k) = Σ_n h1[n]·y(k−n)    [mm/s]                            pos=N−1−L, use="dot"),
        a(k) = Σ_n h2[n]·y(k−n)    [mm/s²]      reversed to sample age n (newest first)

    All three outputs refer to time k−L: exact for polynomials up to degree P, so the lag is L
    samples at low frequency; ``delay_samples`` is the phase delay of a at 2.5 Hz (= L exactly
    in the centred, linear-phase case L = (N−1)/2). L = 0 evaluates at the newest sample (least
    lag, most noise). Defaults N = 21, P = 4, L = 10 (centred): 40 ms of constant delay, chosen
    on the study at 80 and 60 dB (longer windows lower the noise, higher P the peak bias).

    Streaming and batch: :class:`~loadcomp.processing.estimators._fir.FirEstimator` (one (3 × N)·(N)
    product per sample). Warm-up: (y, 0, 0) until N samples are in (``warmup_samples = N − 1``).
    """

    name: ClassVar[str] = "savgol"
    __slots__ = ("lag", "polyorder", "window")

    def __init__(
        self,
        ts_s: float = 0.004,
        window: int = 21,
        polyorder: int = 4,
        lag: int = 10,
    ) -> None:
        super().__init__(ts_s)
        window = int(window)
        polyorder = int(polyorder)
        lag = int(lag)
        if polyorder < 2:
            raise ValueError(f"polyorder must be >= 2 for an acceleration, got {polyorder}")
        if window <= polyorder:
            raise ValueError(f"window ({window}) must be > polyorder ({polyorder})")
        if not 0 <= lag < window:
            raise ValueError(f"lag must be in [0, window − 1 = {window - 1}], got {lag}")
        self.window = window
        self.polyorder = polyorder
        self.lag = lag
        pos = window - 1 - lag
        rows = [
            _savgol_coeffs()(window, polyorder, deriv=d, delta=self.ts_s, pos=pos, use="dot")[::-1]
            for d in (0, 1, 2)
        ]
        self._set_taps(np.array(rows, dtype=float))
        self.reset()

    @property
    def delay_samples(self) -> float:
        h = fir_response(self._taps[2], DELAY_REF_HZ, self.ts_s)
        return phase_delay_samples(h, DELAY_REF_HZ, self.ts_s)


def _savgol_coeffs():  # type: ignore[no-untyped-def]
    """scipy.signal.savgol_coeffs, imported on first use (scipy.signal takes ~1 s to import)."""
    from scipy.signal import savgol_coeffs

    return savgol_coeffs
