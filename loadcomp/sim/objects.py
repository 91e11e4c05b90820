"""Test objects: free air, linear springs with preload and bottoming-out.

Spring law (force compression positive, N): with u the spring compression from its free
(first-contact) height in mm, F = k·u for 0 ≤ u ≤ u_solid, then k·u_solid + k_solid·(u − u_solid)
once the coils are solid, and 0 for u ≤ 0. The depth zero (contact zero point) is where F equals
the preload, u = preload/k: above it the force falls linearly to 0 over preload/k mm.

The spring acts on the tool in the arm's ODE (:mod:`loadcomp.sim.arm`), with its guide's
friction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from loadcomp.sim.params import CellParams

FloatArray = NDArray[np.float64]

SPRINGS: dict[str, tuple[float, float, float]] = {
    # name: (rate N/mm, free length mm, solid length mm). Rates: §5.4 (14.599, 8.981 N/mm from
    # the interferometer). Lengths assumed; TA48's solid stop is reached by an 80 mm stroke
    # with the preload and the arm's overshoot (§5.1: a deeper dynamic test bottomed it out)
    "TA22": (14.60, 210.0, 105.0),
    "TA48": (8.98, 170.0, 90.0),
}


@dataclass(frozen=True)
class Spring:
    """A linear spring with preload zero point and a solid (bottomed-out) stop."""

    rate_n_mm: float
    travel_to_solid_mm: float  # u_solid: compression from free length to solid, mm
    solid_stiffness_n_mm: float
    preload_n: float

    @property
    def zero_offset_mm(self) -> float:
        """Compression u at the contact zero point (depth 0), mm."""
        return self.preload_n / self.rate_n_mm

    @property
    def solid_depth_mm(self) -> float:
        """Depth below the contact zero point at which the spring goes solid, mm."""
        return self.travel_to_solid_mm - self.zero_offset_mm

    def force(self, depth_mm: FloatArray) -> FloatArray:
        """Spring force (N, ≥ 0) at depth below the contact zero point (mm; may be < 0)."""
        return self.force_u(np.asarray(depth_mm, dtype=float) + self.zero_offset_mm)[0]

    def force_u(self, u: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Force (N) and stiffness dF/du (N/mm) at compressions ``u`` (mm)."""
        us, k, ks = self.travel_to_solid_mm, self.rate_n_mm, self.solid_stiffness_n_mm
        f = np.where(u <= 0, 0.0, np.where(u <= us, k * u, k * us + ks * (u - us)))
        kk = np.where(u <= 0, 0.0, np.where(u <= us, k, ks))
        return f, kk


def spring_for(p: CellParams) -> Spring | None:
    """The test object's spring, or None for free air."""
    if p.test_object == "free":
        return None
    if p.test_object == "custom":
        k, free, solid = p.custom_rate_n_mm, p.custom_free_length_mm, p.custom_solid_length_mm
        if solid >= free:
            raise ValueError("custom_solid_length_mm must be < custom_free_length_mm")
    else:
        k, free, solid = SPRINGS[p.test_object]
    return Spring(k, free - solid, p.solid_stiffness_n_mm, p.preload_n)
