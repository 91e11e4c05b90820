"""Shared streaming/batch machinery of the FIR estimators with long windows (savgol, harmonic)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from loadcomp.processing.estimators.base import Estimate, Estimator, FloatArray


class FirEstimator(Estimator):
    """[p, v, a](k) = Σ_n taps[:, n]·y(k−n) over the last N samples (taps by age, newest first).

    Streaming: a doubled ring buffer (every sample stored at i and i + N, so ``ring[i : i + N]``
    is the window in time order, a view) and one (3 × N)·(N) product per sample: about 1 µs in
    CPython whatever N (three Python dot products cost ≈ 0.075 µs per tap). Batch: three
    ``np.convolve(y, taps, "valid")``. Both work on y − y(0) and add y(0) back to p, which
    requires Σ taps_p = 1 and Σ taps_v = Σ taps_a = 0 (true for any fit that holds constants).

    Warm-up: until N samples are in, (y, 0, 0).
    """

    __slots__ = ("_hrev", "_i", "_n", "_ring", "_taps", "_y0")

    def _set_taps(self, taps: FloatArray) -> None:
        """Install the (3, N) taps by age (row 0 → p, 1 → v, 2 → a)."""
        taps = np.asarray(taps, dtype=float)
        if taps.ndim != 2 or taps.shape[0] != 3:
            raise ValueError("taps must have shape (3, N)")
        self._taps = taps
        self._hrev = np.ascontiguousarray(taps[:, ::-1])  # oldest first, as the ring window

    @property
    def window_samples(self) -> int:
        return int(self._taps.shape[1])

    @property
    def warmup_samples(self) -> int:
        return self.window_samples - 1

    def taps(self) -> FloatArray:
        """(3, N) taps of p, v, a by sample age (``taps[:, n]`` multiplies y(k−n))."""
        return self._taps.copy()

    def reset(self) -> None:
        self._ring = np.zeros(2 * self.window_samples)
        self._i = 0
        self._n = 0
        self._y0 = 0.0

    def update(self, t_ns: int, y_mm: float) -> Estimate:
        n = self._n
        if n == 0:
            self._y0 = y_mm
        u = y_mm - self._y0
        ring = self._ring
        m = self._hrev.shape[1]
        i = self._i
        ring[i] = u
        ring[i + m] = u
        i += 1
        if i == m:
            i = 0
        self._i = i
        if n < m - 1:
            self._n = n + 1
            return y_mm, 0.0, 0.0
        p, v, a = self._hrev.dot(ring[i : i + m]).tolist()
        return p + self._y0, v, a

    def batch(
        self, t_ns: NDArray[np.int64], y_mm: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        self.reset()
        y = np.asarray(y_mm, dtype=float)
        m = self.window_samples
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
