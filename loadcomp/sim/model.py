"""The simulated cell: RAPID procedure, robot servo and arm, test object, tool and load cell.

Chain (all deterministic; noise only at the stream outputs):

1. planned path p(t) (RAPID targets, regulated depth; what EGM reports as ``planned_z_mm``);
2. encoder side z_enc(t) = p(t') + T²·p̈(t'), t' = t − servo_delay_s (servo lag and rounding);
3. dynamic deviation at motion reversal: z_pre = z_enc − C·p̈(t') (the arm's inertial
   deflection, deepest at the bottom reversal);
4. arm compliance and backlash: the true tool z = z_pre + δ(F), F = spring(z) (solved exactly);
5. load cell: F_ideal = F − m·(g + a_true); Net F/T gain, saturation, noise, low-pass, counts.

Times in s since the sim epoch; z mm up positive; forces N compression positive; accelerations
mm/s² up positive (the load-cell formula converts to m/s²).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from loadcomp.sim.loadcell import STATUS_SATURATED, NetFtChannel
from loadcomp.sim.motion import (
    COMP,
    HOLD,
    QUINTIC,
    Plan,
    Segment,
    joints_deg,
    quintic,
)
from loadcomp.sim.motion import regulated_depth_factors as _factors
from loadcomp.sim.objects import Compliance, solve_contact, spring_for
from loadcomp.sim.params import G_M_S2, CellParams
from loadcomp.sim.types import (
    CompressionInfo,
    EgmArrays,
    EgmSample,
    FtArrays,
    FtSample,
    StaticState,
    TestStatus,
    Truth,
    TruthArrays,
)

FloatArray = NDArray[np.float64]

BLOCK = 4096
"""Samples per generation block; streams and arrays use the same blocks (bit-identical)."""

_EGM_KEY, _FT_KEY = 1, 2
_HALT_GRID_S = 0.0005


class CellModel:
    """Deterministic simulator of the whole cell for one programmed session.

    ``timeline_s``: duration of the session (idle + procedure + idle), s. ``t_running_on_s`` /
    ``t_running_off_s``: when the RAPID running flag goes TRUE / FALSE. ``halted_at_s``: time of
    the halt after a load-cell saturation (None if the procedure ran to its end).
    """

    def __init__(self, params: CellParams | None = None) -> None:
        self.params = p = params if params is not None else CellParams()
        self._spring = spring_for(p)
        self._comp = Compliance(p)
        self._z_zero = p.contact_zero_z_mm
        self._z_start = p.contact_zero_z_mm + p.clearance_mm
        self.t_running_on_s = p.idle_before_s
        self.halted_at_s: float | None = None
        segs, t_end_proc = self._build()
        self._set_plan(segs, t_end_proc)
        t_sat = self._first_saturation()
        if t_sat is not None:
            self._halt(t_sat + p.halt_delay_s)

    # ------------------------------------------------------------------ planning
    def _build(self) -> tuple[list[Segment], float]:
        p = self.params
        z0, zs = self._z_zero, self._z_start
        segs = [Segment(0.0, HOLD, zs)]
        t = p.idle_before_s + p.settle_s
        segs.append(Segment(t, QUINTIC, zs, coef=quintic(zs, 0.0, 0.0, z0, p.approach_s)))
        t += p.approach_s
        segs.append(Segment(t, HOLD, z0))
        t += p.contact_dwell_s
        steps = [(i, st) for _ in range(p.loops) for i, st in enumerate(p.procedure)]
        # compressions as (step, target, rate, ramp_in, ramp_out); a run ends at a pause
        plan: list[tuple[int, float, float, bool, bool]] = []
        for si, (i, st) in enumerate(steps):
            for c in range(st.count):
                first = c == 0 and (si == 0 or steps[si - 1][1].pause_s > 0)
                last = c == st.count - 1 and (si == len(steps) - 1 or st.pause_s > 0)
                plan.append((i, st.depth_mm, st.rate_cpm, first, last))
        reach = []
        for _, _, rate, _, _ in plan:
            w = 2 * math.pi * rate / 60.0
            reach.append(1.0 - p.servo_rounding_s2 * w * w)
        factors = _factors(len(plan), p.regulator_gain, p.regulator_initial_fraction, reach)
        n = 0
        for i, st in steps:
            per = 60.0 / st.rate_cpm
            for _ in range(st.count):
                _, target, rate, r_in, r_out = plan[n]
                d = factors[n] * target
                segs.append(Segment(t, COMP, z0, depth_mm=d, omega_rad_s=2 * math.pi / per,
                                    period_s=per, step=i, index=n, ramp_in=r_in, ramp_out=r_out,
                                    extras={"target_depth_mm": target, "rate_cpm": rate,
                                            "reached_mm": reach[n] * d}))
                t += per
                n += 1
            if st.pause_s > 0:
                segs.append(Segment(t, HOLD, z0, step=i))
                t += st.pause_s
        segs.append(Segment(t, QUINTIC, z0, coef=quintic(z0, 0.0, 0.0, zs, p.retract_s)))
        t_end = t + p.retract_s
        segs.append(Segment(t_end, HOLD, zs))
        return segs, t_end

    def _set_plan(self, segs: list[Segment], t_off: float) -> None:
        self._segs = segs
        self._plan = Plan(segs)
        self.t_running_off_s = t_off
        self.timeline_s = t_off + self.params.idle_after_s
        self.n_compressions = sum(1 for s in segs if s.kind == COMP)
        self._comps = self._compressions()
        self._done_ends = np.array([c.t_end_s for c in self._comps if c.complete])

    def _first_saturation(self) -> float | None:
        """First time the noise-free Fz reading exceeds the full scale (before any halt)."""
        if self._spring is None:
            return None
        p = self.params
        comps = [s for s in self._segs if s.kind == COMP]
        if comps:  # cheap bound first: can the reading reach the full scale at all?
            depth = max(s.depth_mm for s in comps) + 2.0
            acc = max(2.0 * s.depth_mm * s.omega_rad_s**2 for s in comps) * 1e-3
            bound = (1.0 + p.ft_gain_error) * (float(self._spring.force(np.array([depth]))[0])
                                               + p.tool_mass_kg * (G_M_S2 + acc))
            if bound < p.ft_full_scale_n:
                return None
        t_end = self.t_running_off_s + p.servo_delay_s
        chunk = 200_000 * _HALT_GRID_S
        t0 = self.t_running_on_s
        while t0 < t_end:
            t = np.arange(t0, min(t0 + chunk, t_end), _HALT_GRID_S)
            st = self._state(t)
            fz = (1.0 + p.ft_gain_error) * (st["contact_force_n"] - p.tool_mass_kg
                                            * (G_M_S2 + st["a_true_mm_s2"] * 1e-3))
            over = np.nonzero(np.abs(fz) > p.ft_full_scale_n)[0]
            if len(over):
                return float(t[over[0]])
            t0 += chunk
        return None

    def _halt(self, t_h: float) -> None:
        """Halt at plan time ``t_h``: a quick stop (``halt_stop_s``), then retract to the start."""
        p = self.params
        z, v, a, _, _, _ = self._plan.eval(np.array([t_h]))
        z_stop = float(z[0] + 0.5 * v[0] * p.halt_stop_s)
        keep = [s for s in self._segs if s.t0_s < t_h]
        keep.append(Segment(t_h, QUINTIC, float(z[0]),
                            coef=quintic(float(z[0]), float(v[0]), float(a[0]), z_stop,
                                         p.halt_stop_s),
                            period_s=p.halt_stop_s, ramp_out=True, dynamic=True))
        t_r = t_h + p.halt_stop_s
        keep.append(Segment(t_r, QUINTIC, z_stop,
                            coef=quintic(z_stop, 0.0, 0.0, self._z_start, p.retract_s)))
        keep.append(Segment(t_r + p.retract_s, HOLD, self._z_start))
        self.halted_at_s = t_h
        self._set_plan(keep, t_h)
        self.timeline_s = t_r + p.retract_s + p.idle_after_s

    # ------------------------------------------------------------------ physics
    def _state(self, t: FloatArray) -> dict[str, FloatArray]:
        """Noise-free truth arrays at times ``t`` (s)."""
        p = self.params
        zp, vp, ap, r0, r1, r2 = self._plan.eval(t - p.servo_delay_s)
        t2 = p.servo_rounding_s2
        r = t2 - p.arm_dynamic_compliance_s2
        z_enc = zp + t2 * r0
        z_pre = zp + r * r0
        f, dlt, v, a = solve_contact(self._spring, self._comp, self._z_zero - z_pre,
                                     vp + r * r1, ap + r * r2)
        z = z_pre + dlt
        return {"t_s": t, "z_true_mm": z, "v_true_mm_s": v, "a_true_mm_s2": a,
                "z_encoder_mm": z_enc, "contact_force_n": f,
                "depth_true_mm": np.maximum(self._z_zero - z, 0.0)}

    def truth_arrays(self, t_s: FloatArray) -> TruthArrays:
        """Ground truth at an array of times (s)."""
        d = self._state(np.asarray(t_s, dtype=np.float64))
        return TruthArrays(**d)

    def truth(self, t_s: float) -> Truth:
        """Noise-free ground truth at ``t_s`` (s since the sim epoch)."""
        return self.truth_arrays(np.array([float(t_s)])).at(0)

    def planned_z_mm(self, t_s: FloatArray) -> FloatArray:
        """Planned (EGM-commanded) z at times ``t_s``, mm."""
        return self._plan.eval(np.asarray(t_s, dtype=np.float64))[0]

    def static_state(self, encoder_depth_mm: float) -> StaticState:
        """Equilibrium with the robot holding still at an encoder-side depth (mm)."""
        p = self.params
        z = np.array([float(encoder_depth_mm)])
        f, dlt, _, _ = solve_contact(self._spring, self._comp, z, np.zeros(1), np.zeros(1))
        force = float(f[0])
        return StaticState(encoder_depth_mm=float(encoder_depth_mm),
                           true_depth_mm=float(encoder_depth_mm - dlt[0]),
                           deviation_mm=float(dlt[0]), contact_force_n=force,
                           reading_tared_n=(1.0 + p.ft_gain_error) * force)

    # ------------------------------------------------------------------ RAPID side
    def compressions(self) -> list[CompressionInfo]:
        """The commanded compressions (plan times; the tool follows ``servo_delay_s`` later).

        After a halt the interrupted compression is listed with ``complete`` False.
        """
        return list(self._comps)

    def _compressions(self) -> list[CompressionInfo]:
        out = []
        segs = self._segs
        for i, s in enumerate(segs):
            if s.kind != COMP:
                continue
            end = segs[i + 1].t0_s if i + 1 < len(segs) else s.t0_s + s.period_s
            out.append(CompressionInfo(
                index=s.index, step=s.step, t_start_s=s.t0_s, t_end_s=s.t0_s + s.period_s,
                complete=end >= s.t0_s + s.period_s - 1e-12,
                commanded_depth_mm=s.depth_mm, target_depth_mm=s.extras["target_depth_mm"],
                rate_cpm=s.extras["rate_cpm"], reached_encoder_depth_mm=s.extras["reached_mm"]))
        return out

    def test_status(self, t_s: float) -> TestStatus:
        """RAPID-side test state at ``t_s`` (s since the sim epoch)."""
        running = self.t_running_on_s <= t_s < self.t_running_off_s
        done = int(np.searchsorted(self._done_ends, t_s, side="right"))
        step = -1
        if running:
            seg = self._segs[int(self._plan.index(np.array([float(t_s)]))[0])]
            if seg.step >= 0:
                step = seg.step
        st = self.params.procedure[step] if step >= 0 else None
        return TestStatus(running=running, step=step,
                          depth_mm=st.depth_mm if st else 0.0,
                          rate_cpm=st.rate_cpm if st else 0.0, count=st.count if st else 0,
                          compressions_done=done, finished=t_s >= self.t_running_off_s)

    # ------------------------------------------------------------------ streams / arrays
    def _rng(self, key: tuple[int, ...]) -> np.random.Generator:
        return np.random.Generator(np.random.PCG64(
            np.random.SeedSequence(self.params.seed, spawn_key=key)))

    def _egm_block(self, b: int) -> dict[str, NDArray[np.float64]]:
        """EGM cycles k in [b·BLOCK, (b+1)·BLOCK): truth fields plus send_t_s, z_mm,
        planned_z_mm, joints_deg."""
        p = self.params
        k = np.arange(b * BLOCK, (b + 1) * BLOCK, dtype=np.int64)
        t = (k * p.egm_period_s).astype(np.float64)
        d = self._state(t)
        rng = self._rng((_EGM_KEY, b))
        noise = rng.standard_normal(BLOCK) * p.egm_noise_mm
        jit = np.minimum(np.abs(rng.standard_normal(BLOCK)), 4.0) * p.egm_jitter_s
        z = d["z_encoder_mm"] + noise
        zq = np.rint(z / p.egm_quantum_mm) * p.egm_quantum_mm if p.egm_quantum_mm > 0 else z
        d["send_t_s"] = t + jit
        d["z_mm"] = zq
        d["planned_z_mm"] = self._plan.eval(t)[0]
        d["joints_deg"] = joints_deg(p.tcp_x_mm, p.tcp_y_mm, z, p.tool_length_mm)
        return d

    def _ft_block(self, b: int, rate_hz: float, ch: NetFtChannel) -> _FtBlock:
        """RDT records j in [b·BLOCK, (b+1)·BLOCK); blocks must be taken in order per channel."""
        p = self.params
        j = np.arange(b * BLOCK, (b + 1) * BLOCK, dtype=np.int64)
        t = (j / rate_hz).astype(np.float64)
        d = self._state(t)
        ideal = np.zeros((BLOCK, 6))
        ideal[:, 2] = d["contact_force_n"] - p.tool_mass_kg * (G_M_S2 + d["a_true_mm_s2"] * 1e-3)
        rng = self._rng((_FT_KEY, int(round(rate_hz * 1000)), b))
        counts, status, _ = ch.process(ideal, rng.standard_normal((BLOCK, 6)))
        return _FtBlock(d, counts, status)

    def egm_stream(self) -> EgmStream:
        """EGM feedback stream, successive cycles k = 0, 1, 2, ... (endless)."""
        return EgmStream(self)

    def ft_stream(self, rate_hz: float | None = None) -> FtStream:
        """Net F/T RDT stream at ``rate_hz`` (default ``params.rdt_rate_hz``), j = 0, 1, 2, ..."""
        return FtStream(self, rate_hz)

    def egm_arrays(self, duration_s: float | None = None) -> EgmArrays:
        """All EGM cycles with k·egm_period_s < duration (default ``timeline_s``), as arrays;
        bit-identical to ``egm_stream()``."""
        p = self.params
        n = math.ceil((self.timeline_s if duration_s is None else duration_s) / p.egm_period_s)
        blocks = [self._egm_block(b) for b in range(math.ceil(n / BLOCK))]

        def cat(key: str) -> NDArray[np.float64]:
            return np.concatenate([bl[key] for bl in blocks])[:n]

        truth = TruthArrays(**{f: cat(f) for f in TruthArrays.FIELDS})
        return EgmArrays(k=np.arange(n, dtype=np.int64), t_s=cat("send_t_s"), z_mm=cat("z_mm"),
                         x_mm=np.full(n, p.tcp_x_mm), y_mm=np.full(n, p.tcp_y_mm),
                         planned_z_mm=cat("planned_z_mm"), joints_deg=cat("joints_deg"),
                         truth=truth)

    def ft_arrays(self, rate_hz: float | None = None, duration_s: float | None = None
                  ) -> FtArrays:
        """All RDT records with j/rate < duration (default ``timeline_s``), as arrays; bit-identical
        to ``ft_stream(rate_hz)`` without bias commands."""
        rate = float(rate_hz if rate_hz is not None else self.params.rdt_rate_hz)
        n = math.ceil((self.timeline_s if duration_s is None else duration_s) * rate)
        ch = NetFtChannel(self.params, rate)
        blocks = [self._ft_block(b, rate, ch) for b in range(math.ceil(n / BLOCK))]

        def cat(key: str) -> NDArray[np.float64]:
            return np.concatenate([bl.truth[key] for bl in blocks])[:n]

        truth = TruthArrays(**{f: cat(f) for f in TruthArrays.FIELDS})
        counts = np.concatenate([bl.counts for bl in blocks])[:n]
        status = np.concatenate([bl.status for bl in blocks])[:n]
        return FtArrays(j=np.arange(n, dtype=np.int64), t_s=truth.t_s.copy(), counts=counts,
                        status=status.astype(np.int64), rate_hz=rate, truth=truth)

    def ft_newtons(self, counts: NDArray[np.int64]) -> NDArray[np.float64]:
        """Counts (n×6) back to (Fx, Fy, Fz compression positive, Tx, Ty, Tz) in N and N·m."""
        p = self.params
        s = np.array([p.counts_per_force, p.counts_per_force, p.fz_raw_sign * p.counts_per_force,
                      p.counts_per_torque, p.counts_per_torque, p.counts_per_torque])
        return np.asarray(counts, dtype=np.float64) / s


class EgmStream:
    """Successive EGM cycles; ``next()`` returns :class:`EgmSample` for k = 0, 1, 2, ..."""

    def __init__(self, model: CellModel) -> None:
        self._m = model
        self.k = 0
        self._b = -1
        self._d: dict[str, NDArray[np.float64]] = {}

    def next(self) -> EgmSample:
        """The next EGM cycle."""
        b, i = divmod(self.k, BLOCK)
        if b != self._b:
            self._d = self._m._egm_block(b)
            self._b = b
        d, p = self._d, self._m.params
        jd = d["joints_deg"][i]
        s = EgmSample(k=self.k, t_s=float(d["send_t_s"][i]), z_mm=float(d["z_mm"][i]),
                      x_mm=p.tcp_x_mm, y_mm=p.tcp_y_mm, planned_z_mm=float(d["planned_z_mm"][i]),
                      joints_deg=(float(jd[0]), float(jd[1]), float(jd[2]), float(jd[3]),
                                  float(jd[4]), float(jd[5])),
                      truth=_truth_at(d, i))
        self.k += 1
        return s


class FtStream:
    """Successive Net F/T RDT records; ``next()`` returns :class:`FtSample` for j = 0, 1, ..."""

    def __init__(self, model: CellModel, rate_hz: float | None = None) -> None:
        self._m = model
        self.rate_hz = float(rate_hz if rate_hz is not None else model.params.rdt_rate_hz)
        if not 0 < self.rate_hz <= 7000:
            raise ValueError(f"rate_hz must be in (0, 7000], got {self.rate_hz}")
        self._ch = NetFtChannel(model.params, self.rate_hz)
        self.j = 0
        self._b = -1
        self._d: _FtBlock | None = None
        self._bias = np.zeros(6, dtype=np.int64)
        self._last = np.zeros(6, dtype=np.int64)
        self._have_last = False

    def bias(self) -> None:
        """Software bias (RDT command 0x0042): zero the output at the current reading.

        The current reading is the last record returned (unbiased), or the next one if none has
        been read yet. Saturation is judged on the unbiased reading.
        """
        if not self._have_last:
            b, i = divmod(self.j, BLOCK)
            self._last = self._load(b).counts[i].astype(np.int64)
        self._bias = self._last.copy()

    def _load(self, b: int) -> _FtBlock:
        while self._d is None or self._b < b:  # the filter state needs the blocks in order
            self._b += 1
            self._d = self._m._ft_block(self._b, self.rate_hz, self._ch)
        return self._d

    def next(self) -> FtSample:
        """The next RDT record."""
        b, i = divmod(self.j, BLOCK)
        blk = self._load(b)
        raw = blk.counts[i].astype(np.int64)
        self._last, self._have_last = raw, True
        c = raw - self._bias
        s = FtSample(j=self.j, t_s=float(blk.truth["t_s"][i]),
                     counts=(int(c[0]), int(c[1]), int(c[2]), int(c[3]), int(c[4]), int(c[5])),
                     status=int(blk.status[i]), truth=_truth_at(blk.truth, i))
        self.j += 1
        return s


@dataclass(frozen=True, slots=True)
class _FtBlock:
    truth: dict[str, NDArray[np.float64]]
    counts: NDArray[np.int64]
    status: NDArray[np.int64]


def _truth_at(d: dict[str, NDArray[np.float64]], i: int) -> Truth:
    return Truth(t_s=float(d["t_s"][i]), z_true_mm=float(d["z_true_mm"][i]),
                 v_true_mm_s=float(d["v_true_mm_s"][i]), a_true_mm_s2=float(d["a_true_mm_s2"][i]),
                 z_encoder_mm=float(d["z_encoder_mm"][i]),
                 contact_force_n=float(d["contact_force_n"][i]),
                 depth_true_mm=float(d["depth_true_mm"][i]))


__all__ = ["BLOCK", "STATUS_SATURATED", "CellModel", "EgmStream", "FtStream"]
