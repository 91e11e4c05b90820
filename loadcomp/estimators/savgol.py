"""``savgol``: causal Savitzky–Golay differentiator (least-squares polynomial over a window)."""

from __future__ import annotations

from collections import deque
from operator import mul
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray
from scipy.signal import savgol_coeffs

from loadcomp.estimators._lti import DELAY_REF_HZ, fir_response, phase_delay_samples
from loadcomp.estimators.base import Estimate, Estimator, FloatArray


class SavitzkyGolay(Estimator):
    r"""Least-squares polynomial of degree ``polyorder`` over the last ``window`` samples.

    Model: y(k−n) ≈ Σ_j c_j·(t(k−n) − t(k−L))^j for n = 0..N−1 (N = ``window``, L = ``lag``),
    fitted by least squares; the estimate is the fit and its derivatives at t(k−L)::

        p(k) = Σ_n h0[n]·y(k−n)    [mm]        h_d = savgol_coeffs(N, P, deriv=d, delta=Ts,
        v(k) = Σ_n h1[n]·y(k−n)    [mm/s]                            pos=N−1−L, use="dot")
        a(k) = Σ_n h2[n]·y(k−n)    [mm/s²]

    All three outputs refer to time k−L: exact for polynomials up to degree P, so the lag is L
    samples at low frequency; ``delay_samples`` is the phase delay at 2.5 Hz (= L exactly for
    the centred, linear-phase case L = (N−1)/2). L = 0 evaluates at the newest sample
    (least lag, most noise). Defaults N = 17, P = 4, L = 8 (centred): 32 ms of constant delay,
    noise gain √Σh2² ≈ 0.09/Ts² (diff: √6/Ts²), amplitude error of the 2f = 4 Hz component
    at 120 cpm ≈ 0.3 %.

    Per update: 3 dot products of length N in CPython (``sum(map(mul, h, window))``).
    Warm-up: until N samples are in, returns (y, 0, 0) (``warmup_samples = N − 1``).
    """

    name: ClassVar[str] = "savgol"
    __slots__ = ("_buf", "_h0", "_h1", "_h2", "_n", "lag", "polyorder", "window")

    def __init__(
        self,
        ts_s: float = 0.004,
        window: int = 17,
        polyorder: int = 4,
        lag: int = 8,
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
        # taps in window order (oldest first), as dotted with the buffer
        self._h0 = tuple(float(c) for c in self._coeffs(0, pos))
        self._h1 = tuple(float(c) for c in self._coeffs(1, pos))
        self._h2 = tuple(float(c) for c in self._coeffs(2, pos))
        self.reset()

    def _coeffs(self, deriv: int, pos: int) -> FloatArray:
        c = savgol_coeffs(
            self.window, self.polyorder, deriv=deriv, delta=self.ts_s, pos=pos, use="dot"
        )
        return np.asarray(c, dtype=float)

    @property
    def warmup_samples(self) -> int:
        return self.window - 1

    def coefficients(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """FIR taps (newest first, i.e. h[n] multiplies y(k−n)) of p, v and a."""
        return (
            np.array(self._h0[::-1]),
            np.array(self._h1[::-1]),
            np.array(self._h2[::-1]),
        )

    @property
    def delay_samples(self) -> float:
        h2 = self.coefficients()[2]
        return phase_delay_samples(fir_response(h2, DELAY_REF_HZ, self.ts_s), DELAY_REF_HZ, self.ts_s)

    def reset(self) -> None:
        self._buf: deque[float] = deque(maxlen=self.window)
        self._n = 0

    def update(self, t_ns: int, y_mm: float) -> Estimate:
        buf = self._buf
        buf.append(y_mm)
        if self._n < self.window - 1:
            self._n += 1
            return y_mm, 0.0, 0.0
        return (
            sum(map(mul, self._h0, buf)),
            sum(map(mul, self._h1, buf)),
            sum(map(mul, self._h2, buf)),
        )

    def batch(
        self, t_ns: NDArray[np.int64], y_mm: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        self.reset()
        y = np.asarray(y_mm, dtype=float)
        n = len(y)
        w = self.window
        p = y.copy()
        v = np.zeros_like(y)
        a = np.zeros_like(y)
        if n >= w:
            h0, h1, h2 = self.coefficients()
            # np.convolve(y, h, "valid")[i] = Σ_n h[n]·y(i + w − 1 − n): the window ending at i+w−1
            p[w - 1 :] = np.convolve(y, h0, "valid")
            v[w - 1 :] = np.convolve(y, h1, "valid")
            a[w - 1 :] = np.convolve(y, h2, "valid")
        return p, v, a
