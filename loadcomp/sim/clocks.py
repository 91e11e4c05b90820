"""Oscillators: each device of the cell counts time on its own clock.

True time t (s since the sim epoch) is the physics' integration variable. A device whose
oscillator runs fast by a relative rate error ε (ppm·10⁻⁶; a crystal: tens of ppm) reads
``t_dev = offset + (1 + ε)·t``: after one true second it has counted 1 + ε seconds. Its events
at device times ``n·T`` (the EGM cycle, the Net F/T's 7 kHz ticks, the interferometer's samples)
therefore happen at true times ``(n·T − offset)/(1 + ε)``.

The host receiving the streams has its own clock too: live it is the real clock (the sim epoch
is wall time); offline, :mod:`loadcomp.analysis.simulate` models it (``Links``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Oscillator:
    """``t_dev = offset_s + (1 + rate_error)·t`` (module docstring)."""

    rate_error: float = 0.0
    offset_s: float = 0.0

    @classmethod
    def ppm(cls, ppm: float, offset_s: float = 0.0) -> Oscillator:
        return cls(ppm * 1e-6, offset_s)

    def device(self, t: ArrayLike) -> FloatArray:
        """Device time of true times ``t`` (s)."""
        return self.offset_s + (1.0 + self.rate_error) * np.asarray(t, dtype=np.float64)

    def true(self, t_dev: ArrayLike) -> FloatArray:
        """True time of device times ``t_dev`` (s)."""
        return (np.asarray(t_dev, dtype=np.float64) - self.offset_s) / (1.0 + self.rate_error)

    def device_scalar(self, t: float) -> float:
        return self.offset_s + (1.0 + self.rate_error) * t

    def true_scalar(self, t_dev: float) -> float:
        return (t_dev - self.offset_s) / (1.0 + self.rate_error)
