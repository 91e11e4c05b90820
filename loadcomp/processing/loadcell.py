"""The load-cell reading made a force on the reference scale: filter inversion, gain, offset.

Reading model (what the Net F/T reports on the compression axis, N; compression positive)::

    y = LPF( G·(F_contact − m·(g + a)) + b ) + noise           G: static gain, b: offset

The box's low-pass (``setuserfilter``) is modelled as first order with cutoff f_c and inverted
sample by sample. The time between two records comes from the box's own clock, ``ft_sequence``
(7 kHz ticks), so the inversion is exact whatever the RDT rate and across lost records
(y_j = β_j·y_{j−1} + (1 − β_j)·x_j for an input held over the step)::

    β_j = exp(−2π·f_c·Δt_j),   Δt_j = (ft_sequence_j − ft_sequence_{j−1}) / 7000 Hz
    x_j = (y_j − β_j·y_{j−1}) / (1 − β_j)
    F_cal = (x − b) / G

Without the inversion the 8 Hz filter alone takes 2–4 % off a 2 Hz peak (16 N at 730 N). After a
restart of the box (its counter jumps back or far ahead) the first record is taken as it is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from loadcomp.processing.timeline import DEFAULT_MAX_JUMP, FT_CLOCK_HZ, WRAP32

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True, slots=True)
class LoadCellCalibration:
    """Static gain/offset, the box's low-pass to invert (``filter_hz`` None: none) and the RDT
    rate the configuration expects (``rate_hz`` None: whatever the box streams)."""

    gain: float = 1.0
    offset_n: float = 0.0
    filter_hz: float | None = None
    rate_hz: float | None = None

    def calibrate(self, x: FloatArray) -> FloatArray:
        """De-filtered reading → force on the reference scale, N."""
        return (x - self.offset_n) / self.gain


def step_ticks(ft_sequence: IntArray, previous: int | None) -> IntArray:
    """Box clock ticks (7 kHz) from each record to the one before (0: no usable previous one —
    the first record, or a restart of the box)."""
    n = len(ft_sequence)
    d = np.empty(n, dtype=np.int64)
    d[0] = 0 if previous is None else (int(ft_sequence[0]) - previous) % WRAP32
    d[1:] = (ft_sequence[1:] - ft_sequence[:-1]) % WRAP32
    d[d > DEFAULT_MAX_JUMP] = 0
    return d


class Defilter:
    """Inverse of the first-order low-pass (module docstring) over successive chunks."""

    __slots__ = ("_k", "_prev_seq", "_prev_y")

    def __init__(self, filter_hz: float | None) -> None:
        self._k = None if filter_hz is None else -2.0 * math.pi * filter_hz / FT_CLOCK_HZ
        self._prev_y: float | None = None
        self._prev_seq: int | None = None

    def run(self, y: FloatArray, ft_sequence: IntArray) -> FloatArray:
        """The filter's inputs for readings ``y`` taken at box ticks ``ft_sequence``."""
        y = np.asarray(y, dtype=np.float64)
        if len(y) == 0:
            return y.copy()
        ticks = step_ticks(ft_sequence, self._prev_seq)
        before = np.empty(len(y))
        before[1:] = y[:-1]
        before[0] = y[0] if self._prev_y is None else self._prev_y
        self._prev_y, self._prev_seq = float(y[-1]), int(ft_sequence[-1])
        if self._k is None:
            return y.copy()
        beta = np.exp(self._k * ticks)
        with np.errstate(divide="ignore", invalid="ignore"):
            x = (y - beta * before) / (1.0 - beta)
        return np.where(ticks == 0, y, x)


__all__ = ["Defilter", "LoadCellCalibration", "step_ticks"]
