"""The IRC5: the RAPID procedure, the depth regulator, the path planner, the servo, its clock.

1. **Plan** (RAPID, plan time = the controller's clock): idle, approach (quintic), dwell at the
   contact zero point, the compressions of the procedure table (eq. 4.1 at the regulated depth),
   pauses, retract; a halt (quick stop and retract) after a load-cell overload.
2. **Depth regulator** (§5.1): commanded depth factor f₀ = ``regulator_initial_fraction``,
   f_{i+1} = f_i + gain·(1 − reached_i/target) with reached = the encoder-side depth. The
   executed stroke keeps the commanded depth up to the path's stroke-to-stroke repeatability (a
   seeded relative error per stroke, ``stroke_repeatability``), so it settles in 15–20
   compressions and then scatters.
3. **Path planner** (torque limit): each stroke is executed as x_λ (:mod:`loadcomp.sim.motion`),
   λ = 2·(1 − a_b/a) with a = 4π²f²·d the generated bottom acceleration and
   a_b = a/(1 + (a/a_lim)ⁿ)^(1/n) the allowed one, a_lim = A·(100 cpm/rate)^p
   (A = ``accel_limit_mm_s2``, p = ``accel_limit_rate_exponent``: 1 for a limit on the torque's
   rate of change, 0 for a pure torque limit), λ at most ``accel_limit_max_reshape``. The
   planner plans with its model of the arm, not the test object, so the limit is the same on a
   spring and in free air.
   Eq. 4.1 needs its largest upward acceleration at the bottom, where the joint-2 motors also
   carry the arm's weight; fast deep strokes are limited there, and the rest of the stroke gets
   harder instead (its downward peaks exceed the generated ones).
4. **Servo**: the motor side (what EGM reports) follows the executed path ``servo_delay_s``
   later, exactly (a stiff position loop with feedforward).

Plan times are the controller's clock (``controller_clock_ppm`` against true time); the motor
side at true time t is the executed path at plan time ctrl(t) − servo_delay_s.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from loadcomp.sim.clocks import Oscillator
from loadcomp.sim.motion import COMP, HOLD, QUINTIC, Plan, Segment, quintic
from loadcomp.sim.motion import regulated_depth_factors as _factors
from loadcomp.sim.params import CellParams
from loadcomp.sim.types import CompressionInfo, TestStatus

FloatArray = NDArray[np.float64]

TM_AT_CYCLE_0_MS = 12_345
"""The simulated controller's ms clock (EGM header ``tm``) at cycle 0 of the timeline."""

_STROKE_KEY = 11


def stroke_lambda(p: CellParams, depth_mm: float, omega_rad_s: float) -> float:
    """λ of the executed stroke for a commanded depth (mm) and 2πf (rad/s) (module docstring)."""
    a = depth_mm * omega_rad_s**2
    if a <= 0:
        return 0.0
    rate_cpm = 60.0 * omega_rad_s / (2.0 * math.pi)
    a_lim = p.accel_limit_mm_s2 * (100.0 / rate_cpm) ** p.accel_limit_rate_exponent
    n = p.accel_limit_sharpness
    a_b = a / (1.0 + (a / a_lim) ** n) ** (1.0 / n)
    return min(p.accel_limit_max_reshape, 2.0 * (1.0 - a_b / a))


class Controller:
    """RAPID side and motion of one session (module docstring)."""

    def __init__(self, p: CellParams) -> None:
        self.p = p
        self.clock = Oscillator.ppm(p.controller_clock_ppm)
        self.z_zero = p.contact_zero_z_mm
        self.z_start = p.contact_zero_z_mm + p.clearance_mm
        self.t_running_on_s = p.idle_before_s
        self.halted_at_s: float | None = None
        segs, t_end = self._build()
        self._set(segs, t_end)

    # ------------------------------------------------------------------ planning
    def _build(self) -> tuple[list[Segment], float]:
        p = self.p
        z0, zs = self.z_zero, self.z_start
        segs = [Segment(0.0, HOLD, zs)]
        t = p.idle_before_s + p.settle_s
        segs.append(Segment(t, QUINTIC, zs, coef=quintic(zs, 0.0, 0.0, z0, p.approach_s)))
        t += p.approach_s
        segs.append(Segment(t, HOLD, z0))
        t += p.contact_dwell_s
        steps = [(i, st) for _ in range(p.loops) for i, st in enumerate(p.procedure)]
        plan: list[tuple[float, float, bool, bool]] = []  # target, rate, ramp in, ramp out
        for si, (_, st) in enumerate(steps):
            if st.hold_s > 0:  # press-and-hold rows: no compressions, no regulation
                continue
            for c in range(st.count):
                first = c == 0 and (si == 0 or steps[si - 1][1].pause_s > 0)
                last = c == st.count - 1 and (si == len(steps) - 1 or st.pause_s > 0)
                plan.append((st.depth_mm, st.rate_cpm, first, last))
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(p.seed,
                                                                        spawn_key=(_STROKE_KEY,))))
        jitter = 1.0 + p.stroke_repeatability * rng.standard_normal(len(plan))
        factors = _factors(len(plan), p.regulator_gain, p.regulator_initial_fraction,
                           jitter.tolist())
        n = 0
        for i, st in steps:
            per = 60.0 / st.rate_cpm
            if st.hold_s > 0:
                t = self._press_and_hold(segs, t, i, st.depth_mm, 0.5 * per, st.hold_s,
                                         st.count)
            for _ in range(st.count if st.hold_s == 0 else 0):
                target, rate, r_in, r_out = plan[n]
                cmd = factors[n] * target
                d = cmd * float(jitter[n])  # executed (and reached: the encoder side) depth
                w = 2 * math.pi / per
                segs.append(Segment(t, COMP, z0, depth_mm=d, omega_rad_s=w, period_s=per, step=i,
                                    index=n, ramp_in=r_in, ramp_out=r_out,
                                    extras={"target_depth_mm": target, "rate_cpm": rate,
                                            "commanded_mm": cmd, "reached_mm": d,
                                            "lam": stroke_lambda(p, cmd, w)}))
                t += per
                n += 1
            if st.pause_s > 0:
                segs.append(Segment(t, HOLD, z0, step=i))
                t += st.pause_s
        segs.append(Segment(t, QUINTIC, z0, coef=quintic(z0, 0.0, 0.0, zs, p.retract_s)))
        t_end = t + p.retract_s
        segs.append(Segment(t_end, HOLD, zs))
        return segs, t_end

    def _press_and_hold(self, segs: list[Segment], t: float, step: int, depth_mm: float,
                        move_s: float, hold_s: float, count: int) -> float:
        """``count`` press-and-hold rows from plan time ``t`` (s) on (``ProcedureStep.hold_s``):
        a quintic to ``depth_mm`` below the zero point in ``move_s``, a hold of ``hold_s``, a
        quintic back in ``move_s``; returns the plan time after them."""
        z0 = self.z_zero
        zb = z0 - depth_mm
        for _ in range(count):
            segs.append(Segment(t, QUINTIC, z0, coef=quintic(z0, 0.0, 0.0, zb, move_s),
                                period_s=move_s, step=step))
            t += move_s
            segs.append(Segment(t, HOLD, zb, step=step))
            t += hold_s
            segs.append(Segment(t, QUINTIC, zb, coef=quintic(zb, 0.0, 0.0, z0, move_s),
                                period_s=move_s, step=step))
            t += move_s
        return t

    def _set(self, segs: list[Segment], t_off: float) -> None:
        self.segs = segs
        self.plan = Plan(segs)
        self.lam = np.array([s.extras.get("lam", 0.0) for s in segs])
        self.t_running_off_s = t_off
        self.timeline_s = t_off + self.p.idle_after_s
        self.n_compressions = sum(1 for s in segs if s.kind == COMP)
        self._comps = self._compressions()
        self._done_ends = np.array([c.t_end_s for c in self._comps if c.complete])

    def halt(self, t_h: float) -> None:
        """Halt at plan time ``t_h``: a quick stop from the executed state, then retract."""
        p = self.p
        z, v, a = self.plan.executed(np.array([t_h]), self.lam)
        z_stop = float(z[0] + 0.5 * v[0] * p.halt_stop_s)
        keep = [s for s in self.segs if s.t0_s < t_h]
        keep.append(Segment(t_h, QUINTIC, float(z[0]),
                            coef=quintic(float(z[0]), float(v[0]), float(a[0]), z_stop,
                                         p.halt_stop_s), period_s=p.halt_stop_s))
        t_r = t_h + p.halt_stop_s
        keep.append(Segment(t_r, QUINTIC, z_stop,
                            coef=quintic(z_stop, 0.0, 0.0, self.z_start, p.retract_s)))
        keep.append(Segment(t_r + p.retract_s, HOLD, self.z_start))
        self.halted_at_s = t_h
        self._set(keep, t_h)
        self.timeline_s = t_r + p.retract_s + p.idle_after_s

    # ------------------------------------------------------------------ motion
    def motor(self, t_true: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Motor-side (encoder) z, v, a at true times (mm, mm/s, mm/s²; absolute z)."""
        tc = self.clock.device(t_true) - self.p.servo_delay_s
        z, v, a = self.plan.executed(tc, self.lam)
        k = 1.0 + self.clock.rate_error  # d(plan time)/d(true time)
        return z, v * k, a * k * k

    def planned(self, t_true: FloatArray) -> FloatArray:
        """The planned (commanded, eq. 4.1) z at true times, mm."""
        return self.plan.eval(self.clock.device(t_true))[0]

    # ------------------------------------------------------------------ RAPID side
    def compressions(self) -> list[CompressionInfo]:
        return list(self._comps)

    def _compressions(self) -> list[CompressionInfo]:
        out = []
        segs = self.segs
        for i, s in enumerate(segs):
            if s.kind != COMP:
                continue
            end = segs[i + 1].t0_s if i + 1 < len(segs) else s.t0_s + s.period_s
            out.append(CompressionInfo(
                index=s.index, step=s.step, t_start_s=s.t0_s, t_end_s=s.t0_s + s.period_s,
                complete=end >= s.t0_s + s.period_s - 1e-12,
                commanded_depth_mm=s.extras["commanded_mm"],
                target_depth_mm=s.extras["target_depth_mm"],
                rate_cpm=s.extras["rate_cpm"], reached_encoder_depth_mm=s.extras["reached_mm"]))
        return out

    def test_status(self, tc: float) -> TestStatus:
        """RAPID-side test state at plan time ``tc`` (s)."""
        running = self.t_running_on_s <= tc < self.t_running_off_s
        done = int(np.searchsorted(self._done_ends, tc, side="right"))
        step = -1
        if running:
            seg = self.segs[int(self.plan.index(np.array([float(tc)]))[0])]
            if seg.step >= 0:
                step = seg.step
        st = self.p.procedure[step] if step >= 0 else None
        return TestStatus(running=running, step=step,
                          depth_mm=st.depth_mm if st else 0.0,
                          rate_cpm=st.rate_cpm if st else 0.0, count=st.count if st else 0,
                          compressions_done=done, finished=tc >= self.t_running_off_s)

    def max_demand(self) -> tuple[float, float]:
        """Largest commanded depth (mm) and generated bottom acceleration (mm/s²)."""
        comps = [s for s in self.segs if s.kind == COMP]
        if not comps:
            return 0.0, 0.0
        return (max(s.depth_mm for s in comps),
                max(s.depth_mm * s.omega_rad_s**2 for s in comps))
