"""The lab's reference force per compression: spring rate × interferometer depth at the bottom.

How the lab gets its reference (the study's §5.1, §5.4):

1. the spring rate k (N/mm) and its standard uncertainty u(k) from the static test with the
   interferometer's depth (:func:`loadcomp.processing.static_test.spring_rate`,
   ``depth="interferometer"``; ±0.1–0.15 % at 95 %);
2. the interferometer (``cell/ref/depth``: the mean of its two heads, displacement positive
   down) zeroed at the contact zero point with the preload on — the mean over a window at rest
   there (:func:`zero_offset`);
3. per compression the depth at the bottom: the largest zeroed displacement within the
   compression, refined by a least-squares parabola through the samples within ±``half_ns`` of
   it (:func:`bottom_depths`, the same estimator the peak stage uses for forces);
4. F_ref = k·d̄ with d̄ the mean bottom depth over the counted compressions (the study's
   "spring rate × mean interferometer depth"), or k·dᵢ per compression; standard uncertainty
   u(F) = √((d·u(k))² + (k·u(d))²), u(d) from the interferometer's ±1 ppm (rectangular), the
   zeroing's type A and the bottom fit's scatter (:func:`reference_force`).

Units: times integer ns (one clock for all inputs), depths mm, forces N, rates N/mm. Pure
functions on arrays: no knowledge of where the samples came from (real lab or simulator).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

INTERFEROMETER_PPM = 1.0
"""attocube IDS3010 accuracy, ± ppm of the reading (half-width of a rectangular distribution)."""


def zero_offset(t_ns: IntArray, displacement_mm: FloatArray, start_ns: int, end_ns: int
                ) -> tuple[float, float]:
    """Mean displacement (mm) over [start, end) and its type A standard uncertainty (mm).

    Raises ValueError when the window holds fewer than 10 samples."""
    sel = (t_ns >= start_ns) & (t_ns < end_ns)
    x = displacement_mm[sel]
    if len(x) < 10:
        raise ValueError(f"only {len(x)} interferometer samples in the zeroing window")
    return float(np.mean(x)), float(np.std(x, ddof=1) / math.sqrt(len(x)))


def _parabola_peak(t: FloatArray, y: FloatArray) -> float | None:
    if len(t) < 3:
        return None
    tc = t - t.mean()
    a, b, c = np.polyfit(tc, y, 2)
    if a >= 0:
        return None
    v = c - b * b / (4 * a)
    return float(v)


def bottom_depths(t_ns: IntArray, depth_mm: FloatArray, windows: Sequence[tuple[int, int]],
                  half_ns: int = 25_000_000) -> FloatArray:
    """Depth at the bottom of each compression window [lo, hi) (mm; NaN when no sample):
    the largest depth refined by a parabola through the samples within ±``half_ns``."""
    out = np.full(len(windows), np.nan)
    for i, (lo, hi) in enumerate(windows):
        a, b = np.searchsorted(t_ns, [lo, hi])
        if b <= a:
            continue
        k = a + int(np.argmax(depth_mm[a:b]))
        c, d = np.searchsorted(t_ns, [t_ns[k] - half_ns, t_ns[k] + half_ns + 1])
        v = _parabola_peak((t_ns[c:d] - t_ns[k]).astype(np.float64) * 1e-9, depth_mm[c:d])
        out[i] = v if v is not None else float(depth_mm[k])
    return out


@dataclass(frozen=True)
class ReferenceForce:
    """F_ref (N) and its standard uncertainty (N), and what it was made from."""

    force_n: float
    u_force_n: float
    depth_mm: float
    u_depth_mm: float
    rate_n_mm: float
    u_rate_n_mm: float

    @property
    def u_rel(self) -> float:
        """Relative standard uncertainty u(F)/F."""
        return self.u_force_n / self.force_n if self.force_n else math.inf


def depth_uncertainty(depth_mm: float, u_zero_mm: float, u_scatter_mm: float = 0.0) -> float:
    """u(d): ±1 ppm of the reading (rectangular), the zeroing and the bottoms' scatter, mm."""
    u_ppm = INTERFEROMETER_PPM * 1e-6 * abs(depth_mm) / math.sqrt(3.0)
    return math.sqrt(u_ppm**2 + u_zero_mm**2 + u_scatter_mm**2)


def reference_force(rate_n_mm: float, u_rate_n_mm: float, depth_mm: float, u_depth_mm: float
                    ) -> ReferenceForce:
    """F_ref = k·d with u(F) = √((d·u(k))² + (k·u(d))²) (GUM law of propagation)."""
    f = rate_n_mm * depth_mm
    u = math.hypot(depth_mm * u_rate_n_mm, rate_n_mm * u_depth_mm)
    return ReferenceForce(f, u, depth_mm, u_depth_mm, rate_n_mm, u_rate_n_mm)


def case_reference(rate_n_mm: float, u_rate_n_mm: float, depths_mm: FloatArray,
                   u_zero_mm: float) -> ReferenceForce:
    """The study's per-case reference: k × the mean of the bottom depths; the bottoms' type A
    scatter (s/√n) enters u(d)."""
    d = depths_mm[np.isfinite(depths_mm)]
    if not len(d):
        raise ValueError("no bottom depth to make a reference from")
    mean = float(np.mean(d))
    scatter = float(np.std(d, ddof=1) / math.sqrt(len(d))) if len(d) > 1 else 0.0
    return reference_force(rate_n_mm, u_rate_n_mm, mean,
                           depth_uncertainty(mean, u_zero_mm, scatter))
