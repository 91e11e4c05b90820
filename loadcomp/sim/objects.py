"""Test objects (free air, linear springs with preload and bottoming-out) and the arm's
compliance coupling between the encoder-side and the true tool position.

Spring law (force compression positive, N): with u the spring compression from its free
(first-contact) height in mm, F = k·u for 0 ≤ u ≤ u_solid, then k·u_solid + k_solid·(u − u_solid)
once the coils are solid, and 0 for u ≤ 0. The depth zero (contact zero point) is where F equals
the preload, u = preload/k: above it the force falls linearly to 0 over preload/k mm.

Arm compliance: the contact force pushes the tool up relative to where the encoders say it is,
δ(F) = c1·F + c2·F² + b·(σ((F − F_b)/w) − σ(−F_b/w)) mm, σ the logistic function: the arm's
elastic compliance c1 (optional softening c2) plus the joint backlash b, taken up when the contact
force reverses the net joint torque that gravity preloads (near F_b; the take-up is spread over
≈ ±2w because the joints reverse one after another). With the defaults δ(73 kgf) = 0.85 mm and
δ(45 kgf) = 0.34 mm, the deviations measured on the real cell. The true position solves
z = z_pre + δ(F(z)) (Newton, vectorised).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from loadcomp.sim.params import CellParams

FloatArray = NDArray[np.float64]

SPRINGS: dict[str, tuple[float, float, float]] = {
    # name: (rate N/mm, free length mm, solid length mm); lengths nominal (never solid at ≤ 80 mm)
    "TA22": (14.60, 210.0, 105.0),
    "TA48": (8.98, 260.0, 130.0),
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


class Compliance:
    """δ(F) (mm, tool rises by δ relative to the encoder side) and its derivatives."""

    def __init__(self, p: CellParams) -> None:
        self.c1 = p.compliance_mm_per_n
        self.c2 = p.compliance_mm_per_n2
        self.b = p.backlash_mm
        self.fb = p.backlash_force_n
        self.w = p.backlash_width_n
        self._s0 = float(1.0 / (1.0 + np.exp(self.fb / self.w)))

    def __call__(self, f: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """δ (mm), δ' (mm/N), δ'' (mm/N²) at contact forces ``f`` (N)."""
        x = (f - self.fb) / self.w
        sg = 1.0 / (1.0 + np.exp(-x))
        d = self.c1 * f + self.c2 * f * f + self.b * (sg - self._s0)
        d1 = self.c1 + 2 * self.c2 * f + self.b * sg * (1 - sg) / self.w
        d2 = 2 * self.c2 + self.b * sg * (1 - sg) * (1 - 2 * sg) / self.w**2
        return d, d1, d2


def solve_contact(spring: Spring | None, comp: Compliance, depth_pre_mm: FloatArray,
                  v_pre: FloatArray, a_pre: FloatArray
                  ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """True contact state from the pre-compliance motion.

    ``depth_pre_mm``: depth below the zero point the tool would have without compliance (mm);
    ``v_pre``/``a_pre``: its z velocity/acceleration (mm/s, mm/s², up positive).
    Returns (force N, δ mm, true v mm/s, true a mm/s²); true z = z_pre + δ.
    """
    if spring is None:
        zero = np.zeros_like(depth_pre_mm)
        return zero, zero.copy(), v_pre.copy(), a_pre.copy()
    u_pre = depth_pre_mm + spring.zero_offset_mm
    f = np.zeros_like(u_pre)
    act = np.nonzero(u_pre > 0)[0]  # out of contact F = 0 exactly
    if len(act):
        u_a = u_pre[act]
        f_a = spring.force_u(u_a)[0]  # upper bound (δ ≥ 0)
        f[act] = f_a
        for _ in range(30):  # Newton on G(F) = F − S(u_pre − δ(F)); G' = 1 + S'·δ' ≥ 1
            d, d1, _ = comp(f_a)
            s, kk = spring.force_u(u_a - d)
            step = (f_a - s) / (1.0 + kk * d1)
            f_a = np.maximum(f_a - step, 0.0)
            f[act] = f_a
            # an element stops once converged, so its value never depends on its neighbours
            go = np.abs(step) > 1e-11 * (1.0 + f_a)
            if not go.any():
                break
            act, u_a, f_a = act[go], u_a[go], f_a[go]
    d, d1, d2 = comp(f)
    _, kk = spring.force_u(u_pre - d)
    den = 1.0 + kk * d1
    v = v_pre / den
    a = a_pre / den + d2 * kk * kk * v_pre * v_pre / den**3
    return f, np.where(f > 0, d, 0.0), v, a
