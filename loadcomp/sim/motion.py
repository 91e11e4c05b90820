"""Robot side: the RAPID procedure as a planned path, the depth regulator, the servo and joints.

The planned path is a list of segments (hold, quintic move, compression). A compression of
commanded depth d (mm) at f = rate/60 (Hz), relative to the contact zero point z0, is

    x(τ) = −(d/4)·(1 − cos 2πfτ)²,   0 ≤ τ < 1/f,

so a(τ) = 2dπ²f²·(−cos 2πfτ + cos² 2πfτ − sin² 2πfτ), largest (+4π²f²·d, up) at the bottom.
All evaluation is vectorised and returns z and its first four time derivatives
(mm, mm/s, mm/s², mm/s³, mm/s⁴), z up positive.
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
    dynamic: bool = False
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
        self._dyn = np.array([1.0 if (s.dynamic or s.kind == COMP) else 0.0 for s in segs])

    def index(self, t: FloatArray) -> NDArray[np.intp]:
        """Segment index at plan times ``t`` (before 0: the first segment)."""
        return np.clip(np.searchsorted(self.t0, t, side="right") - 1, 0, len(self.segs) - 1)

    def eval(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray,
                                           FloatArray, FloatArray]:
        """Planned z, v, a at plan times ``t`` (s), and the ramped acceleration ρ·a with its
        first two derivatives (mm/s², mm/s³, mm/s⁴).

        ρ (0…1) weights the servo's dynamic terms (which follow the acceleration): 1 during
        compressions, 0 on holds and approach/retract moves (slow; their terms would be
        negligible). It builds up over the down-stroke of the first compression of a run and dies
        out over the up-stroke of the last one (and over a halt's stop), like a real servo's
        transient, so the encoder-side and true motion stay continuous where a run starts or ends
        (ρ = 1 at every bottom).
        """
        i = self.index(t)
        kind = self._kind[i]
        tau = np.maximum(t - self.t0[i], 0.0)
        z = self._z0[i].copy()
        v = np.zeros_like(t)
        a = np.zeros_like(t)
        j = np.zeros_like(t)
        s = np.zeros_like(t)
        mq = kind == QUINTIC
        if mq.any():
            c = self._coef[i[mq]]
            x = tau[mq]
            z[mq] = c[:, 0] + x * (c[:, 1] + x * (c[:, 2] + x * (c[:, 3] + x * (c[:, 4]
                                                                           + x * c[:, 5]))))
            v[mq] = c[:, 1] + x * (2 * c[:, 2] + x * (3 * c[:, 3] + x * (4 * c[:, 4]
                                                                       + x * 5 * c[:, 5])))
            a[mq] = 2 * c[:, 2] + x * (6 * c[:, 3] + x * (12 * c[:, 4] + x * 20 * c[:, 5]))
            j[mq] = 6 * c[:, 3] + x * (24 * c[:, 4] + x * 60 * c[:, 5])
            s[mq] = 24 * c[:, 4] + x * 120 * c[:, 5]
        mc = kind == COMP
        if mc.any():
            q = self._q[i[mc]]
            w = self._w[i[mc]]
            th = w * tau[mc]
            c1, c2 = np.cos(th), np.cos(2 * th)
            s1, s2 = np.sin(th), np.sin(2 * th)
            w2 = w * w
            z[mc] += q * (1.5 - 2 * c1 + 0.5 * c2)
            v[mc] = q * w * (2 * s1 - s2)
            a[mc] = q * w2 * (2 * c1 - 2 * c2)
            j[mc] = q * w2 * w * (-2 * s1 + 4 * s2)
            s[mc] = q * w2 * w2 * (-2 * c1 + 8 * c2)
        base = self._dyn[i]
        r0, r1, r2 = base * a, base * j, base * s
        mr = (base > 0) & (self._rin[i] | self._rout[i])
        if mr.any():
            ii = i[mr]
            per = self._per[ii]
            x = tau[mr] / per
            one = np.ones_like(x)
            u0, u1, u2 = _smooth(np.clip(2.0 * x, 0.0, 1.0))
            d0, d1, d2 = _smooth(np.clip(2.0 - 2.0 * x, 0.0, 1.0))
            rin, rout = self._rin[ii], self._rout[ii]
            u0, u1, u2 = (np.where(rin, u0, one), np.where(rin, 2 * u1, 0.0),
                          np.where(rin, 4 * u2, 0.0))
            d0, d1, d2 = (np.where(rout, d0, one), np.where(rout, -2 * d1, 0.0),
                          np.where(rout, 4 * d2, 0.0))
            rho = u0 * d0
            rho1 = (u1 * d0 + u0 * d1) / per
            rho2 = (u2 * d0 + 2 * u1 * d1 + u0 * d2) / per**2
            am, jm, sm = a[mr], j[mr], s[mr]
            r0[mr] = rho * am
            r1[mr] = rho1 * am + rho * jm
            r2[mr] = rho2 * am + 2 * rho1 * jm + rho * sm
        return z, v, a, r0, r1, r2


def _smooth(x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Quintic smoothstep 10x³ − 15x⁴ + 6x⁵ and its first two derivatives in x."""
    x2 = x * x
    return (x2 * x * (10 - 15 * x + 6 * x2), 30 * x2 * (1 - 2 * x + x2),
            60 * x * (1 - 3 * x + 2 * x2))


def regulated_depth_factors(n: int, gain: float, initial: float, reach: list[float]) -> list[float]:
    """Commanded/target depth factors of ``n`` compressions under the proportional regulator.

    ``reach[i]``: encoder-side depth reached per commanded depth for compression i (servo
    rounding makes it < 1 for fast deep moves). After compression i the RAPID regulator measures
    the reached depth r_i = reach_i·factor_i·target and sets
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
