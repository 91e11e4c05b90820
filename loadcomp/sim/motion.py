"""Robot side: the RAPID procedure as a path, the executed strokes, the depth regulator, joints.

The planned path is a list of segments (hold, quintic move, compression). A compression of
commanded depth d (mm) at f = rate/60 (Hz), relative to the contact zero point z0, is the
generated profile (the study's eq. 4.1)

    x(τ) = −(d/4)·(1 − cos 2πfτ)² = −d·u²,   u = (1 − cos θ)/2, θ = 2πfτ, 0 ≤ τ < 1/f,

so a(τ) = 2dπ²f²·(−cos θ + cos² θ − sin² θ), largest (+4π²f²·d, up) at the bottom.

**Executed stroke.** The controller's path planner keeps each stroke's depth and period but may
reshape it (:mod:`loadcomp.sim.controller` sets λ per compression from its torque limit)::

    x_λ(τ) = −d·u²·(1 + λ·(1 − u)),   0 ≤ λ < 2

λ = 0 is eq. 4.1. The bottom acceleration is (1 − λ/2)·4π²f²·d; the mean acceleration over a
stroke is zero, so what the bottom loses the rest gains: the down-stroke starts and the up-stroke
ends harder (the downward peaks grow). Depth, period, and zero speed and acceleration at the top
are kept for any λ (u²(1 − u) vanishes to second order there), so strokes join each other and
the holds smoothly (a polynomial in cos θ; x_λ is monotonic in u for λ ≤ 2).

All evaluation is vectorised (mm, mm/s, mm/s²), z up positive, times on the controller's clock.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

HOLD, QUINTIC, COMP = 0, 1, 2


@dataclass
class Segment:
    """One piece of the planned path starting at plan time ``t0_s``."""

    t0_s: float
    kind: int
    z0_mm: float
    coef: tuple[float, float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    depth_mm: float = 0.0
    omega_rad_s: float = 0.0
    period_s: float = 0.0
    step: int = -1
    index: int = -1
    ramp_in: bool = False
    ramp_out: bool = False
    extras: dict[str, float] = field(default_factory=dict)


def quintic(z_a: float, v_a: float, a_a: float, z_b: float, dur_s: float
            ) -> tuple[float, float, float, float, float, float]:
    """Quintic from (z, v, a) = (z_a, v_a, a_a) to (z_b, 0, 0) in ``dur_s`` s (local time)."""
    t = dur_s
    dz = z_b - z_a
    c3 = (20 * dz - 12 * v_a * t - 3 * a_a * t**2) / (2 * t**3)
    c4 = (-30 * dz + 16 * v_a * t + 3 * a_a * t**2) / (2 * t**4)
    c5 = (12 * dz - 6 * v_a * t - a_a * t**2) / (2 * t**5)
    return (z_a, v_a, a_a / 2, c3, c4, c5)


class Plan:
    """Vectorised evaluator of a segment list (the last segment extends to +∞)."""

    def __init__(self, segs: list[Segment]) -> None:
        self.segs = segs
        self.t0 = np.array([s.t0_s for s in segs])
        self._kind = np.array([s.kind for s in segs])
        self._z0 = np.array([s.z0_mm for s in segs])
        self._coef = np.array([s.coef for s in segs])
        self._q = np.array([-s.depth_mm / 4 for s in segs])
        self._w = np.array([s.omega_rad_s for s in segs])
        self._per = np.array([s.period_s if s.period_s > 0 else 1.0 for s in segs])
        self._rin = np.array([s.ramp_in for s in segs])
        self._rout = np.array([s.ramp_out for s in segs])

    def index(self, t: FloatArray) -> NDArray[np.intp]:
        """Segment index at plan times ``t`` (before 0: the first segment)."""
        return np.clip(np.searchsorted(self.t0, t, side="right") - 1, 0, len(self.segs) - 1)

    def eval(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Planned z, v, a at plan times ``t`` (s): mm, mm/s, mm/s²."""
        return self._eval(t, None)

    def executed(self, t: FloatArray, lam: FloatArray) -> tuple[FloatArray, FloatArray,
                                                                 FloatArray]:
        """Executed z, v, a at plan times ``t`` (module docstring); ``lam``: λ per segment."""
        return self._eval(t, lam)

    def _eval(self, t: FloatArray, lam: FloatArray | None
              ) -> tuple[FloatArray, FloatArray, FloatArray]:
        i = self.index(t)
        kind = self._kind[i]
        tau = np.maximum(t - self.t0[i], 0.0)
        z = self._z0[i].copy()
        v = np.zeros_like(t)
        a = np.zeros_like(t)
        mq = kind == QUINTIC
        if mq.any():
            c = self._coef[i[mq]]
            x = tau[mq]
            z[mq] = c[:, 0] + x * (c[:, 1] + x * (c[:, 2] + x * (c[:, 3] + x * (c[:, 4]
                                                                           + x * c[:, 5]))))
            v[mq] = c[:, 1] + x * (2 * c[:, 2] + x * (3 * c[:, 3] + x * (4 * c[:, 4]
                                                                       + x * 5 * c[:, 5])))
            a[mq] = 2 * c[:, 2] + x * (6 * c[:, 3] + x * (12 * c[:, 4] + x * 20 * c[:, 5]))
        mc = kind == COMP
        if mc.any():
            ii = i[mc]
            d = -4.0 * self._q[ii]
            w = self._w[ii]
            th = w * tau[mc]
            cs, sn = np.cos(th), np.sin(th)
            u = 0.5 * (1.0 - cs)
            u1 = 0.5 * w * sn
            u2 = 0.5 * w * w * cs
            zc = u * u
            vc = 2.0 * u * u1
            ac = 2.0 * (u1 * u1 + u * u2)
            if lam is not None:  # + λ·u²(1 − u) and its time derivatives
                ll = lam[ii]
                h = u * u * (1.0 - u)
                hu = 2.0 * u - 3.0 * u * u
                huu = 2.0 - 6.0 * u
                zc = zc + ll * h
                vc = vc + ll * hu * u1
                ac = ac + ll * (huu * u1 * u1 + hu * u2)
            z[mc] += -d * zc
            v[mc] = -d * vc
            a[mc] = -d * ac
        return z, v, a


def _smooth(x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Quintic smoothstep 10x³ − 15x⁴ + 6x⁵ and its first two derivatives in x."""
    x2 = x * x
    return (x2 * x * (10 - 15 * x + 6 * x2), 30 * x2 * (1 - 2 * x + x2),
            60 * x * (1 - 3 * x + 2 * x2))


def regulated_depth_factors(n: int, gain: float, initial: float, reach: list[float]) -> list[float]:
    """Commanded/target depth factors of ``n`` compressions under the proportional regulator.

    ``reach[i]``: encoder-side depth reached per commanded depth for compression i (1 when the
    servo follows the executed stroke, which keeps the commanded depth). After compression i the
    RAPID regulator measures the reached depth r_i = reach_i·factor_i·target and sets
    factor_{i+1} = factor_i + gain·(target − r_i)/target; the factor carries over step changes.
    """
    out: list[float] = []
    f = initial
    for i in range(n):
        out.append(f)
        f = f + gain * (1.0 - reach[i] * f)
    return out


# IRB 6620-like kinematics (mm): base height, shoulder offset, upper arm, forearm, wrist.
_D1, _A1, _A2, _A3, _D4, _D6 = 680.0, 320.0, 975.0, 200.0, 887.0, 200.0


def joints_deg(x_mm: float, y_mm: float, z_mm: FloatArray, tool_length_mm: float
               ) -> NDArray[np.float64]:
    """Plausible IRB 6620 joint angles (deg, n×6) for a vertical, downward-pointing tool.

    Closed-form elbow-up solution with j4 = j6 = 0 (a realistic pose, not the exact ABB model).
    """
    r = np.hypot(x_mm, y_mm) - _A1
    h = z_mm + _D6 + tool_length_mm - _D1
    l3 = float(np.hypot(_A3, _D4))
    dist2 = r * r + h * h
    cos_e = np.clip((dist2 - _A2**2 - l3**2) / (2 * _A2 * l3), -1.0, 1.0)
    elbow = np.arccos(cos_e)  # bend between upper arm and forearm line
    shoulder = np.arctan2(h, r) + np.arctan2(l3 * np.sin(elbow), _A2 + l3 * np.cos(elbow))
    j2 = np.pi / 2 - shoulder  # from vertical, forward positive
    axis = shoulder - elbow - np.arctan2(_A3, _D4)  # forearm axis elevation
    j3 = -axis - j2  # ABB: forearm horizontal at j2 = j3 = 0, pitch-down = j2 + j3
    j5 = np.pi / 2 + axis  # j2 + j3 + j5 = 90°: tool pointing straight down
    out = np.zeros((len(z_mm), 6))
    out[:, 0] = np.degrees(np.arctan2(y_mm, x_mm))
    out[:, 1] = np.degrees(j2)
    out[:, 2] = np.degrees(j3)
    out[:, 4] = np.degrees(j5)
    return out
