"""ATI load cell behind a Net F/T box: gain error, noise, saturation, first-order low-pass, counts.

Reading model (Fz, compression positive, N): an ideal load cell carrying the tool mass m below
its sensing plane reads F_ideal = F_contact − m·(g + a) (a: true tool acceleration, up positive;
free air at rest: −m·g). The Net F/T reports

    raw = LPF( clip((1 + gain_error)·F_ideal, ±full_scale) + noise ),

per axis; the saturation status bits are set for samples whose unclipped value exceeds the full
scale. The low-pass filter is the first-order discrete equivalent (exact for a held input) of the
selected cutoff at the output rate: y_j = y_{j−1} + α·(x_j − y_{j−1}), α = 1 − exp(−2π·fc/rate).
Raw counts are (Fx, Fy, fz_raw_sign·Fz)·counts_per_force and (Tx, Ty, Tz)·counts_per_torque,
rounded to the nearest integer.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from loadcomp.sim.params import NETFT_FILTER_CUTOFF_HZ, CellParams

STATUS_ERROR = 0x80000000
"""Net F/T status word: error summary bit."""
STATUS_SATURATION = 0x00020000
"""Net F/T status word: gauge saturation bit."""
STATUS_SATURATED = STATUS_ERROR | STATUS_SATURATION


def filter_alpha(index: int, rate_hz: float) -> float | None:
    """Smoothing factor α of the first-order filter ``index`` at ``rate_hz`` (None: no filter)."""
    fc = NETFT_FILTER_CUTOFF_HZ[index]
    if fc is None:
        return None
    return 1.0 - math.exp(-2.0 * math.pi * fc / rate_hz)


class NetFtChannel:
    """Stateful block processor for the six axes (filter state carries across blocks)."""

    def __init__(self, p: CellParams, rate_hz: float) -> None:
        self.p = p
        self.alpha = filter_alpha(p.ft_filter_index, rate_hz)
        self._zi: NDArray[np.float64] | None = None
        fs = np.array([p.ft_full_scale_n] * 3 + [p.ft_full_scale_torque_nm] * 3)
        self._fs = fs
        sign = np.array([1.0, 1.0, float(p.fz_raw_sign), 1.0, 1.0, 1.0])
        self._scale = sign * np.array([p.counts_per_force] * 3 + [p.counts_per_torque] * 3)
        self._sigma = np.array([p.ft_noise_xy_n, p.ft_noise_xy_n, p.ft_noise_n]
                               + [p.ft_noise_torque_nm] * 3)

    def process(self, ideal: NDArray[np.float64], normal: NDArray[np.float64]
                ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
        """Turn ideal readings (n×6: N, N, N compression positive, N·m) into counts and status.

        ``normal``: n×6 standard normal draws for the noise. Returns (counts n×6 int64, status n
        int64, filtered readings n×6 in N / N·m with Fz compression positive).
        """
        x = ideal.copy()
        x[:, :3] *= 1.0 + self.p.ft_gain_error
        over = np.abs(x) > self._fs
        x = np.clip(x, -self._fs, self._fs) + normal * self._sigma
        if self.alpha is not None:
            a = self.alpha
            if self._zi is None:
                self._zi = (1.0 - a) * x[0]
            from scipy.signal import lfilter  # deferred: scipy.signal takes ~1 s to import

            y, zf = lfilter([a], [1.0, a - 1.0], x, axis=0, zi=self._zi[None, :])
            self._zi = zf[0]
            x = np.asarray(y)
        counts = np.rint(x * self._scale).astype(np.int64)
        status = np.where(over.any(axis=1), STATUS_SATURATED, 0).astype(np.int64)
        return counts, status, x
