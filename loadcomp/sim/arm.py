"""The flexible arm between the motor encoders and the tool, integrated on a fixed time grid.

Model (vertical, 1-D at the TCP; z up positive, relative to the contact zero point; mm, N, kg,
s; accelerations in mm/s² = 1000·N/kg). The motor side q(t) (what EGM reports) is the servo's
output (:mod:`loadcomp.sim.controller`); beyond it::

    gear  (joint 2, stiffness k1, damping c1, backlash b): force on the link G = k1·g(e),
          e = q − z1 + e0, g the smooth dead zone g(e) = sp(e) + sm(e + b),
          sp(x) = ½(x + √(x² + ε²)), sm(x) = ½(x − √(x² + ε²));
    link  (effective arm mass m1):  m1·z̈1 = G + c1·g'(e)·(q̇ − ż1) − H − W1 − f_b·tanh(ż1/v_s)
    wrist (stiffness k2, damping c2): H = k2·(z1 − z2 + h0) + c2·(ż1 − ż2)
    tool  (wrist + tool mass m2):    m2·z̈2 = H − W2 + F_obj

W = W1 + W2 is the net weight at the TCP after the axis-2 balancing device (W2 = m2·g): at rest
in free air the gear carries W on its upper flank (k1·g(e0) = W defines e0, and q = z1 = z2).
A contact force F pushing up lowers the gear force to W − F; past F = W the gear force reverses
and the link crosses the backlash b onto the other flank — the static deflection is not
proportional to load (Tables 5.1/5.2). Dynamically the gear force also reverses when the
downward inertia of the arm exceeds W (the start of each down-stroke, the end of each up-stroke):
the link crosses the gap and lands on the other flank, which rings both modes (§5.2: the
accelerometer's oscillations around zero acceleration, the deviations at the negative peaks).
Both modes — the gear/link mode (≈ 8 Hz) and the wrist mode — are one ODE; the static deflection,
the overshoot at reversal and the ringing all come out of it.

The test object acts on the tool: F_obj = F_spring(u)·(1 − μ·tanh(ż2/v_s)), u = u0 − z2 the
spring's compression (u0 = preload/k: depth 0 carries the preload), μ the guide friction.

Integration: the state y = (z1, ż1, z2, ż2) on a fixed grid of true time, step Δt. The linear part
(the engaged gear k1, c1; the wrist; the spring's rate while in contact) is discretised exactly
(matrix exponential), with a first-order hold on the motor-side motion (q, q̇ known at every grid
point) and the remaining nonlinear forces (dead zone, friction, bottoming, the preload terms)
held over each step. Deterministic: the same start state and inputs give the same bits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from loadcomp.sim.objects import Spring
from loadcomp.sim.params import G_M_S2, CellParams

FloatArray = NDArray[np.float64]

DT_S = 0.0005
"""Physics step, s (2 kHz): the wrist mode (≈ 60 Hz) has 33 steps per period."""

_S = 1000.0  # N/kg → mm/s²


def dead_zone(e: float, b: float, eps2: float) -> tuple[float, float]:
    """g(e) (mm) and g'(e) of the smooth backlash (module docstring)."""
    r1 = math.sqrt(e * e + eps2)
    eb = e + b
    r2 = math.sqrt(eb * eb + eps2)
    return 0.5 * (e + r1) + 0.5 * (eb - r2), 0.5 * (1.0 + e / r1) + 0.5 * (1.0 - eb / r2)


def dead_zone_array(e: FloatArray, b: float, eps2: float) -> FloatArray:
    """g(e) for arrays (same formula as :func:`dead_zone`)."""
    eb = e + b
    return 0.5 * (e + np.sqrt(e * e + eps2)) + 0.5 * (eb - np.sqrt(eb * eb + eps2))


@dataclass(frozen=True)
class ArmConstants:
    """The arm's numbers in integration units (mm, N, kg, N/mm, N·s/mm)."""

    m1: float
    m2: float
    k1: float
    k2: float
    c1: float
    c2: float
    w1: float
    w2: float
    e0: float
    h0: float
    b: float
    eps2: float
    f_bal: float
    mu_tip: float
    v_s: float

    @classmethod
    def from_params(cls, p: CellParams) -> ArmConstants:
        m1, m2 = p.arm_link_mass_kg, p.arm_wrist_mass_kg + p.tool_mass_kg
        k1, k2 = p.arm_gear_stiffness_n_mm, p.arm_wrist_stiffness_n_mm
        c1 = 2.0 * p.arm_mode1_damping * math.sqrt(k1 * _S * (m1 + m2)) / _S
        c2 = 2.0 * p.arm_mode2_damping * math.sqrt(k2 * _S * m2) / _S
        w2 = m2 * G_M_S2
        w = p.arm_net_weight_n
        if w <= w2:
            raise ValueError(f"arm_net_weight_n ({w} N) must exceed the wrist and tool weight "
                             f"({w2:.1f} N)")
        eps2 = p.backlash_smoothing_mm ** 2
        return cls(m1, m2, k1, k2, c1, c2, w - w2, w2, _solve_g(w / k1, p.backlash_mm, eps2),
                   w2 / k2, p.backlash_mm, eps2, p.balancer_friction_n, p.tip_friction_coefficient,
                   p.friction_speed_mm_s)

    @property
    def weight_n(self) -> float:
        """W: the gear force at rest in free air, N."""
        return self.w1 + self.w2


def _solve_g(target: float, b: float, eps2: float) -> float:
    """e with g(e) = target (g is increasing; bisection to machine precision)."""
    lo, hi = -b - 100.0, target + 100.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if dead_zone(mid, b, eps2)[0] < target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@dataclass(frozen=True)
class Discrete:
    """Exact discretisation of the linear part for one spring rate ``ks`` (0: no contact).

    ``a``/``bq``/``bw``: continuous x' = a·y + bq·(q, q̇) + bw·(w1, w2); ``phi``, ``gq0``,
    ``gq1`` (first-order hold on (q, q̇) at the step's two ends), ``gw``/``gwp`` (the nonlinear
    forces w at the step's start and the previous step's: a first-order hold with the end value
    extrapolated, second order in Δt)."""

    a: FloatArray
    bq: FloatArray
    bw: FloatArray
    phi: FloatArray
    gq0: FloatArray
    gq1: FloatArray
    gw: FloatArray
    gwp: FloatArray

    @classmethod
    def build(cls, c: ArmConstants, ks: float, dt: float) -> Discrete:
        from scipy.linalg import expm

        a = np.zeros((4, 4))
        a[0, 1] = a[2, 3] = 1.0
        a[1, 0] = -(c.k1 + c.k2) * _S / c.m1
        a[1, 1] = -(c.c1 + c.c2) * _S / c.m1
        a[1, 2] = c.k2 * _S / c.m1
        a[1, 3] = c.c2 * _S / c.m1
        a[3, 0] = c.k2 * _S / c.m2
        a[3, 1] = c.c2 * _S / c.m2
        a[3, 2] = -(c.k2 + ks) * _S / c.m2
        a[3, 3] = -c.c2 * _S / c.m2
        bq = np.zeros((4, 2))
        bq[1, 0] = c.k1 * _S / c.m1
        bq[1, 1] = c.c1 * _S / c.m1
        bw = np.zeros((4, 2))
        bw[1, 0] = _S / c.m1
        bw[3, 1] = _S / c.m2
        m = np.zeros((8, 8))  # first-order hold: [[a, bq, 0], [0, 0, I/dt], [0, 0, 0]]·dt
        m[:4, :4] = a * dt
        m[:4, 4:6] = bq * dt
        m[4:6, 6:8] = np.eye(2)
        e = expm(m)
        phi, g1, g2 = e[:4, :4], e[:4, 4:6], e[:4, 6:8]
        mw = np.zeros((8, 8))  # the held forces: first-order hold too, their end value
        mw[:4, :4] = a * dt     # extrapolated from the last two steps (w_{k+1} ≈ 2w_k − w_{k−1})
        mw[:4, 4:6] = bw * dt
        mw[4:6, 6:8] = np.eye(2)
        ew = expm(mw)
        h1, h2 = ew[:4, 4:6], ew[:4, 6:8]
        return cls(a, bq, bw, phi, g1 - g2, g2, h1 + h2, -h2)


@dataclass
class ArmState:
    """State at a grid point: link and tool position (mm, rel. to the contact zero) and speed,
    and the nonlinear forces of the step that ended there (N; the hold extrapolates them)."""

    z1: float
    v1: float
    z2: float
    v2: float
    w1: float = math.nan
    w2: float = math.nan

    def as_tuple(self) -> tuple[float, float, float, float]:
        return (self.z1, self.v1, self.z2, self.v2)


@dataclass(frozen=True)
class BlockResult:
    """One integrated block: n grid points, arrays of length n (the state *at* each point and
    the held forces of the step that starts there), and the state after the last step."""

    y: FloatArray  # n×4: z1, v1, z2, v2
    w: FloatArray  # n×2: held forces on link and tool, N
    f_obj: FloatArray  # n: force of the test object on the tool, N (spring + guide friction)
    contact: NDArray[np.bool_]
    end: ArmState


class Arm:
    """Integrator of the arm with one test object (module docstring)."""

    def __init__(self, p: CellParams, spring: Spring | None, dt: float = DT_S) -> None:
        self.c = ArmConstants.from_params(p)
        self.spring = spring
        self.dt = dt
        self.free = Discrete.build(self.c, 0.0, dt)
        self.touch = Discrete.build(self.c, spring.rate_n_mm, dt) if spring else self.free

    def rest_state(self, q: float) -> ArmState:
        """Free-air rest with the motor side at q (no contact there)."""
        c = self.c  # the gear carries W (k1·g(e0) = W), the wrist W2: the held forces cancel
        return ArmState(q, 0.0, q, 0.0, c.weight_n - c.w1 - c.k2 * c.h0, c.k2 * c.h0 - c.w2)

    def integrate(self, start: ArmState, q: FloatArray, vq: FloatArray) -> BlockResult:
        """Steps from grid point 0 to len(q) − 1 (q, q̇ at every grid point, mm and mm/s); the
        result holds the n − 1 points before the last and the state at the last."""
        c, sp = self.c, self.spring
        n = len(q) - 1
        uq = np.column_stack((q, vq))
        cq_f = (uq[:-1] @ self.free.gq0.T + uq[1:] @ self.free.gq1.T).tolist()
        cq_t = (uq[:-1] @ self.touch.gq0.T + uq[1:] @ self.touch.gq1.T).tolist() if sp else cq_f
        (f00, f01, f02, f03), (f10, f11, f12, f13), (f20, f21, f22, f23), (f30, f31, f32, f33) = \
            self.free.phi.tolist()
        (g00, g01), (g10, g11), (g20, g21), (g30, g31) = self.free.gw.tolist()
        (p00, p01), (p10, p11), (p20, p21), (p30, p31) = self.free.gwp.tolist()
        (t00, t01, t02, t03), (t10, t11, t12, t13), (t20, t21, t22, t23), (t30, t31, t32, t33) = \
            self.touch.phi.tolist()
        (h00, h01), (h10, h11), (h20, h21), (h30, h31) = self.touch.gw.tolist()
        (s00, s01), (s10, s11), (s20, s21), (s30, s31) = self.touch.gwp.tolist()
        ql, vql = q.tolist(), vq.tolist()
        ys: list[tuple[float, float, float, float]] = []
        ws: list[tuple[float, float]] = []
        fo: list[float] = []
        tc: list[bool] = []
        k1, c1, b, eps2, e0 = c.k1, c.c1, c.b, c.eps2, c.e0
        base1 = -c.w1 - c.k2 * c.h0
        base2 = c.k2 * c.h0 - c.w2
        fb, vs, mu = c.f_bal, c.v_s, c.mu_tip
        u0 = sp.zero_offset_mm if sp else 0.0
        ks = sp.rate_n_mm if sp else 0.0
        us = sp.travel_to_solid_mm if sp else math.inf
        kss = (sp.solid_stiffness_n_mm - ks) if sp else 0.0
        w2c = base2 + ks * u0  # in contact: the rate's −ks·z2 part is in the discrete matrices
        tanh, sqrt = math.tanh, math.sqrt
        y0, y1, y2, y3 = start.z1, start.v1, start.z2, start.v2
        v1p, v2p = start.w1, start.w2
        for k in range(n):
            qk = ql[k]
            d = qk - y0
            e = d + e0
            r1 = sqrt(e * e + eps2)
            eb = e + b
            r2 = sqrt(eb * eb + eps2)
            w1 = (k1 * (0.5 * (e + r1) + 0.5 * (eb - r2) - d)
                  + c1 * (0.5 * (e / r1 - eb / r2)) * (vql[k] - y1) + base1)
            if fb:
                w1 -= fb * tanh(y1 / vs)
            ys.append((y0, y1, y2, y3))
            u = u0 - y2
            if u > 0.0 and ks:
                fs = ks * u
                w2 = w2c
                if u > us:
                    fs += kss * (u - us)
                    w2 += kss * (u - us)
                fr = -mu * fs * tanh(y3 / vs)
                w2 += fr
                fo.append(fs + fr)
                tc.append(True)
                cq = cq_t[k]
                y0, y1, y2, y3 = (
                    t00 * y0 + t01 * y1 + t02 * y2 + t03 * y3 + h00 * w1 + h01 * w2
                    + s00 * v1p + s01 * v2p + cq[0],
                    t10 * y0 + t11 * y1 + t12 * y2 + t13 * y3 + h10 * w1 + h11 * w2
                    + s10 * v1p + s11 * v2p + cq[1],
                    t20 * y0 + t21 * y1 + t22 * y2 + t23 * y3 + h20 * w1 + h21 * w2
                    + s20 * v1p + s21 * v2p + cq[2],
                    t30 * y0 + t31 * y1 + t32 * y2 + t33 * y3 + h30 * w1 + h31 * w2
                    + s30 * v1p + s31 * v2p + cq[3])
            else:
                w2 = base2
                fo.append(0.0)
                tc.append(False)
                cq = cq_f[k]
                y0, y1, y2, y3 = (
                    f00 * y0 + f01 * y1 + f02 * y2 + f03 * y3 + g00 * w1 + g01 * w2
                    + p00 * v1p + p01 * v2p + cq[0],
                    f10 * y0 + f11 * y1 + f12 * y2 + f13 * y3 + g10 * w1 + g11 * w2
                    + p10 * v1p + p11 * v2p + cq[1],
                    f20 * y0 + f21 * y1 + f22 * y2 + f23 * y3 + g20 * w1 + g21 * w2
                    + p20 * v1p + p21 * v2p + cq[2],
                    f30 * y0 + f31 * y1 + f32 * y2 + f33 * y3 + g30 * w1 + g31 * w2
                    + p30 * v1p + p31 * v2p + cq[3])
            ws.append((w1, w2))
            v1p, v2p = w1, w2
        return BlockResult(np.array(ys).reshape(n, 4), np.array(ws).reshape(n, 2),
                           np.array(fo), np.array(tc, dtype=bool),
                           ArmState(y0, y1, y2, y3, v1p, v2p))

    def accelerations(self, r: BlockResult, q: FloatArray, vq: FloatArray
                      ) -> tuple[FloatArray, FloatArray]:
        """Link and tool acceleration (mm/s²) at the block's grid points (the ODE's right-hand
        side with the held forces)."""
        uq = np.column_stack((q, vq))
        out = []
        for dsc in (self.free, self.touch):
            out.append(r.y @ dsc.a.T + uq @ dsc.bq.T + r.w @ dsc.bw.T)
        acc = np.where(r.contact[:, None], out[1], out[0])
        return acc[:, 1], acc[:, 3]

    # ------------------------------------------------------------------ statics
    def static(self, q: float) -> tuple[float, float, float]:
        """Equilibrium with the motor side held at q (mm, rel. to the contact zero), friction
        at rest zero: (link z1, tool z2, force of the object F), mm and N.

        The same force laws as :meth:`integrate` with all speeds zero: the gear carries W − F,
        the wrist W2 − F, the object pushes F(z2)."""
        c, sp = self.c, self.spring

        def force(z2: float) -> float:
            if sp is None:
                return 0.0
            return float(sp.force_u(np.array([sp.zero_offset_mm - z2]))[0][0])

        def residual(e: float) -> tuple[float, float, float]:
            f = c.weight_n - c.k1 * dead_zone(e, c.b, c.eps2)[0]  # object force that balances
            z1 = q + c.e0 - e
            z2 = z1 + c.h0 - (c.w2 - f) / c.k2
            return f - force(z2), z1, z2

        # F(e) falls with e and the spring force rises as the tool goes down (e larger): the
        # residual decreases monotonically in e
        lo, hi = -c.b - 50.0, c.e0 + 1e-9
        if residual(hi)[0] >= 0.0:  # no contact force needed: free-air rest
            z1 = q
            return z1, z1, 0.0
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if residual(mid)[0] > 0.0:
                lo = mid
            else:
                hi = mid
        _, z1, z2 = residual(0.5 * (lo + hi))
        return z1, z2, force(z2)
