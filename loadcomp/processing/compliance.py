"""The arm's static deflection under load: δ(F), what the encoders do not see.

The contact force lifts the tool above the encoder position: z_true = z_enc + δ(F), with
δ(F) = C·F (``compliance_mm_per_kgf``, from the static test) or a piecewise-linear table (F, δ)
from static tests at several loads. The estimators see z_enc + δ(max(F_mes, 0)) with F_mes at the
pose time (F_mes includes −m·a, tens of N, i.e. < 0.06 mm: its effect on the estimated
acceleration is below 0.1 %). Forces N (compression positive), deflections mm (tool up positive).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
KGF_N = 9.80665


@dataclass(frozen=True, slots=True)
class Compliance:
    """δ(F) in mm for a contact force F ≥ 0 N: piecewise linear through the points (F ascending,
    starting at (0, 0)), extrapolated with the last segment's slope."""

    forces_n: tuple[float, ...]
    deflections_mm: tuple[float, ...]

    @classmethod
    def linear(cls, mm_per_kgf: float) -> Compliance:
        """δ = C·F with C in mm/kgf."""
        return cls((0.0, KGF_N), (0.0, mm_per_kgf))

    @classmethod
    def from_table(cls, points: Sequence[tuple[float, float]]) -> Compliance:
        pts = sorted((float(f), float(d)) for f, d in points)
        if not pts or pts[0][0] > 0.0:
            pts.insert(0, (0.0, 0.0))
        if len(pts) < 2:
            raise ValueError("a compliance table needs at least one point with F > 0")
        fs = tuple(p[0] for p in pts)
        if any(b <= a for a, b in zip(fs, fs[1:], strict=False)):
            raise ValueError("compliance table forces must be distinct")
        return cls(fs, tuple(p[1] for p in pts))

    def delta(self, f_n: FloatArray) -> FloatArray:
        """δ (mm) at contact forces ``f_n`` (N)."""
        fs = np.asarray(self.forces_n)
        ds = np.asarray(self.deflections_mm)
        f = np.asarray(f_n, dtype=np.float64)
        j = np.clip(np.searchsorted(fs, f, side="right") - 1, 0, len(fs) - 2)
        return ds[j] + (ds[j + 1] - ds[j]) * ((f - fs[j]) / (fs[j + 1] - fs[j]))

    def delta_at(self, f_n: float) -> float:
        """δ (mm) at one force (N)."""
        return float(self.delta(np.array([f_n]))[0])

    def table(self) -> list[tuple[float, float]]:
        return list(zip(self.forces_n, self.deflections_mm, strict=True))


__all__ = ["KGF_N", "Compliance"]
