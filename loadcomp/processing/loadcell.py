"""The load-cell reading made a force on the reference scale: filter inversion, gain, offset.

Reading model (what the Net F/T reports on the compression axis, N; compression positive)::

    y = LPF( G·(F_contact − m·(g + a)) + b ) + noise           G: static gain, b: offset

The box's low-pass (``setuserfilter``) is modelled as first order, cutoff f_c at the RDT rate f_s,
α = 1 − exp(−2π·f_c/f_s), and inverted sample by sample (exact for the discrete filter
y_j = y_{j−1} + α·(x_j − y_{j−1})); then the static gain and offset from a reference scale
(``loadcomp spring-rate`` → loadcell_gain) are removed::

    x_j = (y_j − (1 − α)·y_{j−1}) / α          (after a gap of g samples: β = (1 − α)^{g+1},
                                                 x_j = (y_j − β·y_{j−1}) / (1 − β), held input)
    F_cal = (x − b) / G

Without the inversion the 8 Hz filter alone takes 2–4 % off a 2 Hz peak (16 N at 730 N).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True, slots=True)
class LoadCellCalibration:
    """Static gain/offset and the box's low-pass to invert (``filter_hz`` None: none)."""

    gain: float = 1.0
    offset_n: float = 0.0
    filter_hz: float | None = None
    rate_hz: float = 1000.0

    @property
    def alpha(self) -> float | None:
        """α of the first-order filter at the RDT rate (None: no filter to invert)."""
        if self.filter_hz is None:
            return None
        return 1.0 - math.exp(-2.0 * math.pi * self.filter_hz / self.rate_hz)

    def calibrate(self, x: FloatArray) -> FloatArray:
        """De-filtered reading → force on the reference scale, N."""
        return (x - self.offset_n) / self.gain


class Defilter:
    """Inverse of the first-order low-pass (module docstring) over successive chunks."""

    __slots__ = ("_alpha", "_prev")

    def __init__(self, alpha: float | None) -> None:
        self._alpha = alpha
        self._prev: float | None = None

    def run(self, y: FloatArray, gap: IntArray) -> FloatArray:
        """The filter's inputs for readings ``y`` (``gap``: records missing before each)."""
        y = np.asarray(y, dtype=np.float64)
        n = len(y)
        a = self._alpha
        if n == 0:
            return y.copy()
        prev = self._prev
        self._prev = float(y[-1])
        if a is None:
            return y.copy()
        beta = 1.0 - a
        before = np.empty(n)
        before[1:] = y[:-1]
        before[0] = y[0] if prev is None else prev
        x = (y - beta * before) / a
        if prev is None:
            x[0] = y[0]
        g = np.asarray(gap)
        for j in np.flatnonzero(g != 0).tolist():
            if j == 0 and prev is None:
                continue
            bg = beta ** (int(g[j]) + 1)
            x[j] = (float(y[j]) - bg * float(before[j])) / (1.0 - bg)
        return x


__all__ = ["Defilter", "LoadCellCalibration"]
