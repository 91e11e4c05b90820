r"""``accel_kf``: Kalman filter fusing the EGM position with the tool accelerometer (causal)."""

from __future__ import annotations

import math
from typing import ClassVar

from loadcomp.processing.accel import G_STANDARD_MM_S2 as G_MM_S2
from loadcomp.processing.estimators.base import Estimate, Estimator

Cov = tuple[float, float, float, float, float, float, float, float, float, float]
"""A symmetric 4×4 covariance by its upper triangle, row by row: P00 P01 P02 P03 P11 P12 P13
P22 P23 P33 (units of the states' products)."""


class AccelKalman(Estimator):
    r"""EGM position + tool accelerometer → acceleration.

    State x = [p (mm), v (mm/s), a (mm/s²), b (mm/s²)]: the tool's position, velocity and
    acceleration (z up positive) and the accelerometer's bias. Between events (a pose, a reading)
    the motion is a white-jerk process and the bias a random walk; each event is a measurement at
    its own time on the common timeline::

        x⁻ = F(Δt)·x,   P⁻ = F P Fᵀ + Q(Δt)
        F(Δt) = [[1, Δt, Δt²/2, 0], [0, 1, Δt, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
        Q(Δt) = q_j·[[Δt⁵/20, Δt⁴/8, Δt³/6], [Δt⁴/8, Δt³/3, Δt²/2], [Δt³/6, Δt²/2, Δt]] ⊕ q_b·Δt
        pose (EGM, compliance-corrected):  y = p + n_p,         σ_p = ``sigma_pos_mm``
        accelerometer (side input accel):  f − g = a + b + n_a,  σ_a = ``sigma_acc_mm_s2``

    with q_j = ``jerk_mm_s3``² · 1 s (the jerk's spectral density), q_b = ``bias_walk_mm_s2``² / s,
    g = 9806.65 mm/s² (the sensor's unit; the local gravity's difference is bias). The
    accelerometer carries the fast motion the EGM cannot see (the wrist's ringing, the arm's
    bending: the EGM reports the motor side, so σ_p is mm-sized); the EGM position pins the
    velocity and the bias, so the estimate neither drifts nor needs the bias at rest. Defaults:
    chosen on the free-air identification session (80 mm, 120 cpm, seed 1000, not a campaign
    case) by the RMS error against the simulator's tool acceleration.

    The estimate at τ lags the tool by ``lag_ms`` (``delay_samples``), which the compensator's
    delay matching takes: the newest reading's mean age at a pose (measured at 2.5 Hz: 4.0 ms
    with the MOT1100's 10 ms readings against 4 ms poses, 0 with 1 kHz readings), plus the
    sensor's own lag (its low-pass, the link's latency beyond the clock fit), not modelled here
    but identified in free air like every estimator's delay (:mod:`loadcomp.calibration.delay`).
    ``update`` returns the posterior (p, v, a) at the pose (Joseph-form update).

    Both measurements read a sum of states (h = e_p, or e_a + e_b), so with c = P·h and
    s = hᵀ·P·h + r the Joseph form (I − k·hᵀ)·P·(I − k·hᵀ)ᵀ + r·k·kᵀ, k = c/s, is
    P − k·cᵀ − c·kᵀ + s·k·kᵀ: written out on P's upper triangle (:data:`Cov`, symmetric by
    construction), as F·P·Fᵀ + Q is; a 4×4 in plain floats costs a few µs, numpy's calls ten
    times that.
    """

    name: ClassVar[str] = "accel_kf"
    side_inputs: ClassVar[tuple[str, ...]] = ("accel",)
    __slots__ = ("_p", "_t", "_x", "bias_walk_mm_s2", "jerk_mm_s3", "lag_ms",
                 "p0_bias_mm_s2", "sigma_acc_mm_s2", "sigma_pos_mm")

    def __init__(self, ts_s: float = 0.004, jerk_mm_s3: float = 1.0e5,
                 sigma_pos_mm: float = 1.0, sigma_acc_mm_s2: float = 30.0,
                 bias_walk_mm_s2: float = 1.0, p0_bias_mm_s2: float = 300.0,
                 lag_ms: float = 4.0) -> None:
        super().__init__(ts_s)
        for nm, val in (("jerk_mm_s3", jerk_mm_s3), ("sigma_pos_mm", sigma_pos_mm),
                        ("sigma_acc_mm_s2", sigma_acc_mm_s2), ("p0_bias_mm_s2", p0_bias_mm_s2)):
            if not val > 0:
                raise ValueError(f"{nm} must be > 0, got {val}")
        if bias_walk_mm_s2 < 0 or lag_ms < 0:
            raise ValueError("bias_walk_mm_s2 and lag_ms must be ≥ 0")
        self.jerk_mm_s3 = float(jerk_mm_s3)
        self.sigma_pos_mm = float(sigma_pos_mm)
        self.sigma_acc_mm_s2 = float(sigma_acc_mm_s2)
        self.bias_walk_mm_s2 = float(bias_walk_mm_s2)
        self.p0_bias_mm_s2 = float(p0_bias_mm_s2)
        self.lag_ms = float(lag_ms)
        self.reset()

    @property
    def delay_samples(self) -> float:
        return self.lag_ms * 1e-3 / self.ts_s

    def reset(self) -> None:
        self._x: tuple[float, float, float, float] | None = None  # p, v, a, b
        self._p: Cov = (0.0,) * 10
        self._t = 0

    def _predict(self, t_ns: int) -> None:
        """x⁻ = F·x, P⁻ = F·P·Fᵀ + Q over Δt = t − the last event (class docstring)."""
        assert self._x is not None
        dt = (t_ns - self._t) * 1e-9
        if dt <= 0:
            return
        self._t = t_ns
        h = dt * dt / 2
        p, v, a, b = self._x
        self._x = (p + dt * v + h * a, v + dt * a, a, b)
        p00, p01, p02, p03, p11, p12, p13, p22, p23, p33 = self._p
        # M = F·P, row by row (rows 2 and 3 are P's); then P⁻ = M·Fᵀ on the upper triangle
        m01 = p01 + dt * p11 + h * p12
        m02 = p02 + dt * p12 + h * p22
        m12 = p12 + dt * p22
        qj = self.jerk_mm_s3 ** 2
        d2 = dt * dt
        d3 = d2 * dt
        self._p = ((p00 + dt * p01 + h * p02) + dt * m01 + h * m02 + qj * d3 * d2 / 20,
                   m01 + dt * m02 + qj * d2 * d2 / 8,
                   m02 + qj * d3 / 6,
                   p03 + dt * p13 + h * p23,
                   (p11 + dt * p12) + dt * m12 + qj * d3 / 3,
                   m12 + qj * d2 / 2,
                   p13 + dt * p23,
                   p22 + qj * dt,
                   p23,
                   p33 + self.bias_walk_mm_s2 ** 2 * dt)

    def _correct(self, c: tuple[float, float, float, float], hph: float, innovation: float,
                 r: float) -> None:
        """The Joseph-form update (class docstring) with c = P·h, hph = hᵀ·P·h and the
        innovation y − hᵀ·x⁻."""
        assert self._x is not None
        s = hph + r
        k0, k1, k2, k3 = (ci / s for ci in c)
        p, v, a, b = self._x
        self._x = (p + k0 * innovation, v + k1 * innovation, a + k2 * innovation,
                   b + k3 * innovation)
        c0, c1, c2, c3 = c
        p00, p01, p02, p03, p11, p12, p13, p22, p23, p33 = self._p
        self._p = (p00 - 2 * k0 * c0 + s * k0 * k0,
                   p01 - k0 * c1 - c0 * k1 + s * k0 * k1,
                   p02 - k0 * c2 - c0 * k2 + s * k0 * k2,
                   p03 - k0 * c3 - c0 * k3 + s * k0 * k3,
                   p11 - 2 * k1 * c1 + s * k1 * k1,
                   p12 - k1 * c2 - c1 * k2 + s * k1 * k2,
                   p13 - k1 * c3 - c1 * k3 + s * k1 * k3,
                   p22 - 2 * k2 * c2 + s * k2 * k2,
                   p23 - k2 * c3 - c2 * k3 + s * k2 * k3,
                   p33 - 2 * k3 * c3 + s * k3 * k3)

    def observe(self, stream: str, t_ns: int, value: float) -> None:
        if stream != "accel":
            raise NotImplementedError(f"{self.name} takes no side input {stream!r}")
        if self._x is None:  # nothing before the first pose (the side streams start with it)
            return
        self._predict(t_ns)
        _, _, p02, p03, _, p12, p13, p22, p23, p33 = self._p
        c = (p02 + p03, p12 + p13, p22 + p23, p23 + p33)  # P·h, h = e_a + e_b
        x = self._x
        self._correct(c, c[2] + c[3], value - G_MM_S2 - (x[2] + x[3]),
                      self.sigma_acc_mm_s2 ** 2)

    def update(self, t_ns: int, y_mm: float) -> Estimate:
        if self._x is None:
            self._x = (y_mm, 0.0, 0.0, 0.0)
            self._p = (self.sigma_pos_mm ** 2, 0.0, 0.0, 0.0, 100.0 ** 2, 0.0, 0.0,
                       1000.0 ** 2, 0.0, self.p0_bias_mm_s2 ** 2)
            self._t = t_ns
            return y_mm, 0.0, 0.0
        self._predict(t_ns)
        p00, p01, p02, p03 = self._p[:4]
        self._correct((p00, p01, p02, p03), p00, y_mm - self._x[0], self.sigma_pos_mm ** 2)
        x = self._x
        return x[0], x[1], x[2]


class AccelKalmanHeld(AccelKalman):
    r"""``accel_kf``'s filter read a fixed ``hold_ms`` behind the pose: the same lag at every pose.

    At a pose, ``accel_kf``'s estimate carries the newest reading, which is 0 to 10 ms old with
    the MOT1100 (a reading every 10 ms, a pose every 4 ms). Between readings the white-jerk
    model holds â constant. So â(τ) is a staircase whose lag swings over the reading interval,
    and its error is about jerk × (age − mean age): the delay matching can take the mean age,
    not the swing. Measured in free air on the simulated cell (error against −F_mes/m, the
    tool's acceleration the load cell gives), the swing is most of the error at high rates:
    at 65 mm / 140 cpm the rms error is 1150–1190 mm/s² at ages of 0–2 and 8–10 ms against 350
    at 4–6 ms.

    This estimator runs the same filter and keeps its posterior (p, v, a) just after each
    reading. At pose τ it returns them interpolated at τ − ``hold_ms``: a cubic through the two
    readings on each side (Lagrange), linear where there is one (the first readings, or a reading
    later than the hold: extrapolated from the last two, by one reading interval at most). Linear
    between readings 10 ms apart cuts the 10–12 Hz ringing's peaks by up to ≈ 6 %; measured at
    65 mm / 140 cpm in free air, the cubic with the 22 ms hold takes the mean peak deviation from
    0.148 kgf (linear, 12 ms hold) to 0.066 (the campaign's ``--generalise`` case). Before two
    readings, and when the readings stop, it returns the filter's posterior at τ (the stream is
    then out: :mod:`loadcomp.processing.sides`). Its lag
    is ``hold_ms`` + ``lag_ms`` (the sensor's own, beyond the hold; identified in free air like
    every estimator's delay, :mod:`loadcomp.calibration.delay`). ``hold_ms``: two reading
    intervals plus the reading's transfer jitter (22 ms for the MOT1100; 3 ms for a 1 kHz
    sensor). The filter's parameters are ``accel_kf``'s.
    """

    name: ClassVar[str] = "accel_kfl"
    __slots__ = ("_held", "hold_ms")

    def __init__(self, ts_s: float = 0.004, jerk_mm_s3: float = 1.0e5,
                 sigma_pos_mm: float = 1.0, sigma_acc_mm_s2: float = 30.0,
                 bias_walk_mm_s2: float = 1.0, p0_bias_mm_s2: float = 300.0,
                 lag_ms: float = 0.0, hold_ms: float = 22.0) -> None:
        if not hold_ms > 0:
            raise ValueError(f"hold_ms must be > 0, got {hold_ms}")
        self.hold_ms = float(hold_ms)
        super().__init__(ts_s, jerk_mm_s3, sigma_pos_mm, sigma_acc_mm_s2, bias_walk_mm_s2,
                         p0_bias_mm_s2, lag_ms)

    @property
    def delay_samples(self) -> float:
        return (self.hold_ms + self.lag_ms) * 1e-3 / self.ts_s

    def reset(self) -> None:
        super().reset()
        self._held: list[tuple[int, float, float, float]] = []  # (t ns, p, v, a) per reading

    def observe(self, stream: str, t_ns: int, value: float) -> None:
        super().observe(stream, t_ns, value)
        if self._x is not None and (not self._held or t_ns > self._held[-1][0]):
            x = self._x
            self._held.append((t_ns, x[0], x[1], x[2]))

    def update(self, t_ns: int, y_mm: float) -> Estimate:
        now = super().update(t_ns, y_mm)
        h = self._held
        tq = t_ns - round(self.hold_ms * 1e6)
        while len(h) > 3 and h[2][0] <= tq:  # (τ only grows: one reading before tq's is kept)
            del h[0]
        if len(h) < 2 or tq < h[0][0] or tq > 2 * h[-1][0] - h[-2][0]:
            return now  # (no readings behind τ yet, or none for more than an interval)
        if len(h) >= 4 and h[1][0] <= tq < h[2][0]:
            return _cubic(h[:4], tq)
        (t0, *x0), (t1, *x1) = (h[0], h[1]) if tq <= h[1][0] else (h[-2], h[-1])
        w = (tq - t0) / (t1 - t0)
        p, v, a = (u + (e - u) * w for u, e in zip(x0, x1, strict=True))
        return p, v, a


def _cubic(pts: list[tuple[int, float, float, float]], tq: int) -> Estimate:
    """(p, v, a) at ``tq`` (ns) on the Lagrange cubic through four (t ns, p, v, a)."""
    ts = [q[0] for q in pts]
    w = [math.prod((tq - ts[m]) / (ts[j] - ts[m]) for m in range(4) if m != j)
         for j in range(4)]
    p, v, a = (sum(w[j] * pts[j][i] for j in range(4)) for i in (1, 2, 3))
    return p, v, a


__all__ = ["AccelKalman", "AccelKalmanHeld"]
