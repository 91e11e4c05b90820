"""The simulated cell: one physics, sampled by every device on its own clock.

- :mod:`loadcomp.sim.controller`: RAPID plan, depth regulator, path planner, servo (motor side);
- :mod:`loadcomp.sim.arm` / :mod:`loadcomp.sim.trajectory`: the flexible arm and the test object,
  integrated on a fixed grid of true time, block by block;
- samplers: EGM (the controller's cycle), the Net F/T (:mod:`loadcomp.sim.loadcell`, its 7 kHz
  clock), the interferometer and the accelerometer (:mod:`loadcomp.sim.instruments`).

Streams and arrays are cut into the same blocks and draw their noise per block, so they are
bit-identical; the physics depends on nothing but the params, so every process that builds the
same :class:`CellModel` (robot_sim, netft_sim, ``loadcomp simulate``) sees the same motion.
Times are s since the sim epoch (true time) unless named otherwise; z mm up positive; forces N
compression positive; accelerations mm/s² up positive.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np
from numpy.typing import NDArray

from loadcomp.sim.controller import Controller
from loadcomp.sim.instruments import Accelerometer, Interferometer
from loadcomp.sim.loadcell import STATUS_SATURATED, NetFtBox
from loadcomp.sim.motion import HOLD, QUINTIC, Segment, joints_deg, quintic
from loadcomp.sim.objects import spring_for
from loadcomp.sim.params import G_M_S2, CellParams
from loadcomp.sim.trajectory import BLOCK_S, CACHE_BLOCKS, Sampled, Trajectory
from loadcomp.sim.types import (
    CompressionInfo,
    EgmArrays,
    EgmSample,
    FtArrays,
    FtSample,
    RefAccelArrays,
    RefDepthArrays,
    StaticState,
    TestStatus,
    Truth,
    TruthArrays,
)

FloatArray = NDArray[np.float64]
_Block = TypeVar("_Block")

EGM_BLOCK = 64
"""EGM cycles per generation block (≈ 0.26 s): streams and arrays use the same blocks (the same
bits), and a live simulator computes one block at a time without stalling its stream long
(netft_ingest re-sends its start after 100 ms of silence)."""
FT_BLOCK = 256
"""RDT records per generation block (≈ 0.26 s at 1 kHz)."""
PREFETCH_BLOCKS = 2
"""Blocks a live stream keeps computed ahead: a block whose computation is held up (a loaded
machine) still never makes the simulated box fall silent (at one block ahead, the e2e runs saw
≈ 100 ms silences at a block boundary, enough for netft_ingest to re-send start)."""
REF_BLOCK = 1024
"""Interferometer samples / accelerometer readings per generation block."""
BLOCK = FT_BLOCK

_EGM_KEY, _FT_KEY, _ITF_KEY, _ACC_KEY = 1, 2, 3, 4


class CellModel:
    """Deterministic simulator of the whole cell for one programmed session.

    ``timeline_s``: duration of the session (idle + procedure + idle), s. ``t_running_on_s`` /
    ``t_running_off_s``: when the RAPID running flag goes TRUE / FALSE (controller clock).
    ``halted_at_s``: plan time of the halt after a load-cell overload (None if the procedure ran
    to its end).
    """

    def __init__(self, params: CellParams | None = None, *, cache_s: float | None = None,
                 _controller: Controller | None = None) -> None:
        """``cache_s``: keep up to that much integrated motion (s; None: ≈ 100 s,
        :data:`~loadcomp.sim.trajectory.CACHE_BLOCKS`) — an offline session that fits is
        integrated once instead of once per stream."""
        self.params = p = params if params is not None else CellParams()
        self.ctrl = _controller if _controller is not None else Controller(p)
        self.spring = spring_for(p)
        blocks = CACHE_BLOCKS if cache_s is None else max(1, math.ceil(cache_s / BLOCK_S))
        self.trajectory = Trajectory(p, self.ctrl, self.spring, cache_blocks=blocks)
        if self._may_overload():  # a halt changes the timeline: find it now
            self.trajectory.integrate_until(self.ctrl.t_running_off_s + 1.0)

    @classmethod
    def step_test(cls, params: CellParams, depth_mm: float, *, move_s: float = 0.25,
                  hold_s: float = 8.0) -> CellModel:
        """The cell running a step-and-hold instead of the procedure: after the approach and the
        dwell, a fast move (minimum-jerk, ``move_s``) to ``depth_mm`` below the contact zero
        point (encoder side), held ``hold_s``, then the retract (the §6.2.4 observation)."""
        ctrl = Controller(params)
        p = params
        z0 = ctrl.z_zero
        zd = z0 - depth_mm
        t = p.idle_before_s + p.settle_s + p.approach_s + p.contact_dwell_s
        segs = [s for s in ctrl.segs if s.t0_s < t]
        segs.append(Segment(t, QUINTIC, z0, coef=quintic(z0, 0.0, 0.0, zd, move_s)))
        segs.append(Segment(t + move_s, HOLD, zd))
        t_r = t + move_s + hold_s
        segs.append(Segment(t_r, QUINTIC, zd, coef=quintic(zd, 0.0, 0.0, ctrl.z_start,
                                                             p.retract_s)))
        segs.append(Segment(t_r + p.retract_s, HOLD, ctrl.z_start))
        ctrl._set(segs, t_r + p.retract_s)
        return cls(params, _controller=ctrl)

    def _may_overload(self) -> bool:
        """Can the gauges reach the full scale at all? (cheap bound: deepest command + 10 mm,
        twice the largest generated acceleration)."""
        sp, p = self.spring, self.params
        if sp is None:
            return False
        depth, acc = self.ctrl.max_demand()
        f = float(sp.force(np.array([depth + 10.0]))[0])
        bound = self.trajectory.gain_immediate * (f + p.tool_mass_kg * (G_M_S2 + 2e-3 * acc))
        return bool(bound >= p.ft_full_scale_n)

    # ------------------------------------------------------------------ RAPID side
    @property
    def timeline_s(self) -> float:
        return self.ctrl.timeline_s

    @property
    def t_running_on_s(self) -> float:
        return self.ctrl.t_running_on_s

    @property
    def t_running_off_s(self) -> float:
        return self.ctrl.t_running_off_s

    @property
    def halted_at_s(self) -> float | None:
        return self.ctrl.halted_at_s

    @property
    def n_compressions(self) -> int:
        return self.ctrl.n_compressions

    def compressions(self) -> list[CompressionInfo]:
        """The commanded compressions (plan times on the controller's clock; the motor side
        follows ``servo_delay_s`` later). After a halt the interrupted compression is listed
        with ``complete`` False."""
        return self.ctrl.compressions()

    def test_status(self, t_s: float) -> TestStatus:
        """RAPID-side test state at true time ``t_s``."""
        return self.ctrl.test_status(self.ctrl.clock.device_scalar(t_s))

    def planned_z_mm(self, t_s: FloatArray) -> FloatArray:
        """Planned (commanded, eq. 4.1) z at true times ``t_s``, mm."""
        return self.ctrl.planned(np.asarray(t_s, dtype=np.float64))

    def plan_to_true_s(self, t_plan: float) -> float:
        """True time of a plan (controller clock) time, s."""
        return self.ctrl.clock.true_scalar(t_plan)

    # ------------------------------------------------------------------ physics
    def sample(self, t_s: FloatArray) -> Sampled:
        """The motion at true times (absolute z): tool, link, motor side, object force."""
        return self.trajectory.sample(np.asarray(t_s, dtype=np.float64))

    def truth_arrays(self, t_s: FloatArray) -> TruthArrays:
        """Ground truth at an array of true times (s)."""
        return _truth(self.sample(t_s), self.params.contact_zero_z_mm)

    def truth(self, t_s: float) -> Truth:
        """Noise-free ground truth at true time ``t_s``."""
        return self.truth_arrays(np.array([float(t_s)])).at(0)

    def static_state(self, encoder_depth_mm: float) -> StaticState:
        """Equilibrium with the robot holding still at an encoder-side depth (mm): the arm's
        force balance (:meth:`loadcomp.sim.arm.Arm.static`) and the settled reading."""
        p = self.params
        _, z2, f = self.trajectory.arm.static(-float(encoder_depth_mm))
        true_depth = -z2
        return StaticState(encoder_depth_mm=float(encoder_depth_mm), true_depth_mm=true_depth,
                           deviation_mm=float(encoder_depth_mm) - true_depth,
                           contact_force_n=f, reading_tared_n=(1.0 + p.ft_gain_error) * f)

    # ------------------------------------------------------------------ EGM
    def _rng(self, key: tuple[int, ...]) -> np.random.Generator:
        return np.random.Generator(np.random.PCG64(
            np.random.SeedSequence(self.params.seed, spawn_key=key)))

    def egm_tick_s(self, k: NDArray[np.int64]) -> FloatArray:
        """True times of EGM cycles k (the controller's clock counts k·egm_period_s)."""
        return self.ctrl.clock.true(k * self.params.egm_period_s)

    def _egm_block(self, b: int) -> dict[str, NDArray[np.float64]]:
        p = self.params
        k = np.arange(b * EGM_BLOCK, (b + 1) * EGM_BLOCK, dtype=np.int64)
        tc = (k * p.egm_period_s).astype(np.float64)
        t = self.ctrl.clock.true(tc)
        s = self.sample(t)
        d = _truth_dict(s, p.contact_zero_z_mm)
        rng = self._rng((_EGM_KEY, b))
        noise = rng.standard_normal(EGM_BLOCK) * p.egm_noise_mm
        jit = np.minimum(np.abs(rng.standard_normal(EGM_BLOCK)), 4.0) * p.egm_jitter_s
        z = s.z_motor + noise
        zq = np.rint(z / p.egm_quantum_mm) * p.egm_quantum_mm if p.egm_quantum_mm > 0 else z
        d["send_t_s"] = t + jit
        d["t_ctrl_s"] = tc
        d["z_mm"] = zq
        d["planned_z_mm"] = self.ctrl.plan.eval(tc)[0]
        d["joints_deg"] = joints_deg(p.tcp_x_mm, p.tcp_y_mm, z, p.tool_length_mm)
        return d

    def egm_stream(self) -> EgmStream:
        """EGM feedback stream, successive cycles k = 0, 1, 2, ... (endless)."""
        return EgmStream(self)

    def egm_arrays(self, duration_s: float | None = None) -> EgmArrays:
        """All EGM cycles with a true tick time < duration (default ``timeline_s``), as arrays;
        bit-identical to ``egm_stream()``."""
        p = self.params
        dur = self.timeline_s if duration_s is None else duration_s
        n = math.ceil(self.ctrl.clock.device_scalar(dur) / p.egm_period_s)
        blocks = [self._egm_block(b) for b in range(math.ceil(n / EGM_BLOCK))]

        def cat(key: str) -> NDArray[np.float64]:
            return np.concatenate([bl[key] for bl in blocks])[:n]

        truth = TruthArrays(**{f: cat(f) for f in TruthArrays.FIELDS})
        return EgmArrays(k=np.arange(n, dtype=np.int64), t_s=cat("send_t_s"),
                         t_ctrl_s=cat("t_ctrl_s"), z_mm=cat("z_mm"),
                         x_mm=np.full(n, p.tcp_x_mm), y_mm=np.full(n, p.tcp_y_mm),
                         planned_z_mm=cat("planned_z_mm"), joints_deg=cat("joints_deg"),
                         truth=truth)

    # ------------------------------------------------------------------ Net F/T
    def ft_box(self, rate_hz: float | None = None) -> NetFtBox:
        """A fresh Net F/T block processor (its filter state starts at the epoch)."""
        rate = float(rate_hz if rate_hz is not None else self.params.rdt_rate_hz)
        return NetFtBox(self.params, self.trajectory, rate)

    def _ft_block(self, b: int, box: NetFtBox) -> _FtBlock:
        """RDT records j in [b·FT_BLOCK, (b+1)·FT_BLOCK); in order per box."""
        j0 = b * FT_BLOCK
        rng = self._rng((_FT_KEY, box.div, b))
        pre = rng.standard_normal((box.ticks_needed(j0, FT_BLOCK), 6))
        post = rng.standard_normal((FT_BLOCK, 6))
        counts, status, _ = box.process(j0, FT_BLOCK, pre, post)
        j = np.arange(j0, j0 + FT_BLOCK, dtype=np.int64)
        t = box.record_time_s(j)
        return _FtBlock(_truth_dict(self.sample(t), self.params.contact_zero_z_mm), counts,
                        status, j * box.div, t + self.params.ft_latency_s)

    def ft_stream(self, rate_hz: float | None = None, *, prefetch: bool = False) -> FtStream:
        """Net F/T RDT stream at ``rate_hz`` (default ``params.rdt_rate_hz``), j = 0, 1, 2, ...

        ``prefetch``: compute the next block in a worker thread while this one is read (a live
        simulator whose only physics consumer is this stream: same blocks, same order, the
        same bits)."""
        return FtStream(self, rate_hz, prefetch=prefetch)

    def ft_arrays(self, rate_hz: float | None = None, duration_s: float | None = None
                  ) -> FtArrays:
        """All RDT records whose internal sample is before ``duration_s`` (true time, default
        ``timeline_s``), as arrays; bit-identical to ``ft_stream(rate_hz)`` without bias."""
        box = self.ft_box(rate_hz)
        dur = self.timeline_s if duration_s is None else duration_s
        n = math.ceil(box.clock.device_scalar(dur) / (box.div * box.tick_s))
        blocks = [self._ft_block(b, box) for b in range(math.ceil(n / FT_BLOCK))]

        def cat(key: str) -> NDArray[np.float64]:
            return np.concatenate([bl.truth[key] for bl in blocks])[:n]

        truth = TruthArrays(**{f: cat(f) for f in TruthArrays.FIELDS})
        counts = np.concatenate([bl.counts for bl in blocks])[:n]
        status = np.concatenate([bl.status for bl in blocks])[:n]
        seq = np.concatenate([bl.ft_sequence for bl in blocks])[:n]
        sent = np.concatenate([bl.sent_s for bl in blocks])[:n]
        return FtArrays(j=np.arange(n, dtype=np.int64), t_s=truth.t_s.copy(), t_sent_s=sent,
                        ft_sequence=seq, counts=counts, status=status.astype(np.int64),
                        rate_hz=float(rate_hz if rate_hz is not None else self.params.rdt_rate_hz),
                        truth=truth)

    def ft_newtons(self, counts: NDArray[np.int64]) -> NDArray[np.float64]:
        """Counts (n×6) back to (Fx, Fy, Fz compression positive, Tx, Ty, Tz) in N and N·m."""
        p = self.params
        s = np.array([p.counts_per_force, p.counts_per_force, p.fz_raw_sign * p.counts_per_force,
                      p.counts_per_torque, p.counts_per_torque, p.counts_per_torque])
        return np.asarray(counts, dtype=np.float64) / s

    # ------------------------------------------------------------------ instruments
    def ref_stream(self, kind: str, *, prefetch: bool = False) -> RefStream:
        """The interferometer (``"depth"``) or the accelerometer (``"accel"``) sample by sample,
        bit-identical to the arrays (``prefetch``: see :class:`RefStream`)."""
        if kind not in ("depth", "accel"):
            raise ValueError(f"kind must be 'depth' or 'accel', got {kind!r}")
        return RefStream(self, kind, prefetch=prefetch)

    def ref_depth_arrays(self, duration_s: float | None = None) -> RefDepthArrays:
        """Interferometer samples with a true time < duration (default ``timeline_s``)."""
        itf = Interferometer(self.params, self.trajectory)
        dur = self.timeline_s if duration_s is None else duration_s
        n = math.ceil(itf.clock.device_scalar(dur) / itf.period_s)
        parts = [self.ref_depth_block(itf, b) for b in range(math.ceil(n / REF_BLOCK))]
        cat = [np.concatenate([pt[k] for pt in parts])[:n] for k in range(5)]
        return RefDepthArrays(np.arange(n, dtype=np.int64), cat[0], cat[1], cat[2], cat[3],
                              cat[4])

    def ref_depth_block(self, itf: Interferometer, b: int) -> list[FloatArray]:
        """Block b of the interferometer: true time, device time, head A, head B, mean."""
        i = np.arange(b * REF_BLOCK, (b + 1) * REF_BLOCK, dtype=np.int64)
        ha, hb = itf.heads(i, self._rng((_ITF_KEY, b)).standard_normal((REF_BLOCK, 2)))
        return [itf.true_time_s(i), itf.device_time_s(i), ha, hb, 0.5 * (ha + hb)]

    def ref_accel_arrays(self, duration_s: float | None = None) -> RefAccelArrays:
        """Accelerometer readings with a true time < duration (default ``timeline_s``)."""
        acc = Accelerometer(self.params, self.trajectory)
        dur = self.timeline_s if duration_s is None else duration_s
        n = math.ceil(acc.clock.device_scalar(dur) / (acc.per * 1e-3))
        parts = [self.ref_accel_block(acc, b) for b in range(math.ceil(n / REF_BLOCK))]
        t = np.concatenate([pt[0] for pt in parts])[:n]
        ts = np.concatenate([pt[1] for pt in parts])[:n]
        g = np.concatenate([pt[2] for pt in parts])[:n]
        return RefAccelArrays(np.arange(n, dtype=np.int64), t, ts, g)

    def ref_accel_block(self, acc: Accelerometer, b: int) -> list[FloatArray]:
        """Block b of the accelerometer (in order per instance): true time, ms stamp, n×3 g."""
        i = np.arange(b * REF_BLOCK, (b + 1) * REF_BLOCK, dtype=np.int64)
        g = acc.process(b * REF_BLOCK, REF_BLOCK,
                        self._rng((_ACC_KEY, b)).standard_normal((REF_BLOCK, 3)))
        return [acc.reading_time_s(i), acc.timestamp_ms(i), g]


class _InOrder(Generic[_Block]):
    """Blocks 0, 1, 2 … of a stream whose state (a filter) needs them computed in order; with
    ``prefetch``, one worker thread keeps :data:`PREFETCH_BLOCKS` computed ahead of the one in
    use, so a live simulator never stops sending while a block is computed."""

    def __init__(self, compute: Callable[[int], _Block], *, prefetch: bool, name: str) -> None:
        self._compute = compute
        self._pool = ThreadPoolExecutor(1, thread_name_prefix=name) if prefetch else None
        self._ahead: deque[Future[_Block]] = deque()  # blocks being computed, in order
        self.b = -1
        self.d: _Block | None = None

    def load(self, b: int) -> _Block:
        """Block b (b ≥ the last one loaded)."""
        while self.d is None or self.b < b:
            nb = self.b + 1
            self.d = self._ahead.popleft().result() if self._ahead else self._compute(nb)
            self.b = nb
            if self._pool is not None:  # one worker: the blocks are computed in order
                queued = nb + len(self._ahead)
                while len(self._ahead) < PREFETCH_BLOCKS:
                    queued += 1
                    self._ahead.append(self._pool.submit(self._compute, queued))
        return self.d

    def close(self) -> None:
        """Drop the blocks not yet started (the process exits after at most the running one)."""
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)


class RefStream:
    """Successive reference-instrument samples (``kind`` "depth" or "accel"), in order.

    ``peek_t_s()``: true time of the next sample; ``next()``: (index, device time s, values):
    depth: (displacement, head A, head B) mm; accel: (x, y, z) g, the device time being its
    ms timestamp / 1000. ``prefetch``: the accelerometer's next blocks (≈ 10 s of motion each,
    about a second to integrate) are computed ahead on a thread of their own."""

    def __init__(self, model: CellModel, kind: str, *, prefetch: bool = False) -> None:
        self._m = model
        self.kind = kind
        self._itf = Interferometer(model.params, model.trajectory) if kind == "depth" else None
        self.i = 0
        self._b = -1
        self._d: list[FloatArray] = []
        self._acc: _InOrder[list[FloatArray]] | None = None
        if kind == "accel":
            acc = Accelerometer(model.params, model.trajectory)
            self._acc = _InOrder(lambda b: model.ref_accel_block(acc, b), prefetch=prefetch,
                                 name="accel-prefetch")

    def _load(self, b: int) -> list[FloatArray]:
        if self._acc is not None:
            return self._acc.load(b)
        assert self._itf is not None
        if b != self._b:
            self._d, self._b = self._m.ref_depth_block(self._itf, b), b
        return self._d

    def close(self) -> None:
        """Stop computing ahead (see :meth:`_InOrder.close`)."""
        if self._acc is not None:
            self._acc.close()

    def peek_t_s(self) -> float:
        b, i = divmod(self.i, REF_BLOCK)
        return float(self._load(b)[0][i])

    def next(self) -> tuple[int, float, tuple[float, float, float]]:
        b, i = divmod(self.i, REF_BLOCK)
        d = self._load(b)
        self.i += 1
        if self._itf is not None:
            return self.i - 1, float(d[1][i]), (float(d[4][i]), float(d[2][i]), float(d[3][i]))
        g = d[2][i]
        return self.i - 1, float(d[1][i]) / 1000.0, (float(g[0]), float(g[1]), float(g[2]))


class EgmStream:
    """Successive EGM cycles; ``next()`` returns :class:`EgmSample` for k = 0, 1, 2, ..."""

    def __init__(self, model: CellModel) -> None:
        self._m = model
        self.k = 0
        self._b = -1
        self._d: dict[str, NDArray[np.float64]] = {}

    def next(self) -> EgmSample:
        """The next EGM cycle."""
        b, i = divmod(self.k, EGM_BLOCK)
        if b != self._b:
            self._d = self._m._egm_block(b)
            self._b = b
        d, p = self._d, self._m.params
        jd = d["joints_deg"][i]
        s = EgmSample(k=self.k, t_s=float(d["send_t_s"][i]), t_ctrl_s=float(d["t_ctrl_s"][i]),
                      z_mm=float(d["z_mm"][i]), x_mm=p.tcp_x_mm, y_mm=p.tcp_y_mm,
                      planned_z_mm=float(d["planned_z_mm"][i]),
                      joints_deg=(float(jd[0]), float(jd[1]), float(jd[2]), float(jd[3]),
                                  float(jd[4]), float(jd[5])),
                      truth=_truth_at(d, i))
        self.k += 1
        return s


class FtStream:
    """Successive Net F/T RDT records; ``next()`` returns :class:`FtSample` for j = 0, 1, ..."""

    def __init__(self, model: CellModel, rate_hz: float | None = None, *,
                 prefetch: bool = False) -> None:
        self._m = model
        self.rate_hz = float(rate_hz if rate_hz is not None else model.params.rdt_rate_hz)
        self._box = model.ft_box(self.rate_hz)
        self.j = 0
        box = self._box
        self._blocks = _InOrder(lambda b: model._ft_block(b, box), prefetch=prefetch,
                                name="ft-prefetch")
        self._bias = np.zeros(6, dtype=np.int64)
        self._last = np.zeros(6, dtype=np.int64)
        self._have_last = False

    def record_time_s(self, j: int) -> float:
        """True time of record j's internal sample (without computing it)."""
        return float(self._box.record_time_s(np.array([j], dtype=np.int64))[0])

    def bias(self) -> None:
        """Software bias (RDT command 0x0042): zero the output at the current reading.

        The current reading is the last record returned (unbiased), or the next one if none has
        been read yet. Saturation is judged on the unbiased reading.
        """
        if not self._have_last:
            b, i = divmod(self.j, FT_BLOCK)
            self._last = self._load(b).counts[i].astype(np.int64)
        self._bias = self._last.copy()

    def _load(self, b: int) -> _FtBlock:
        return self._blocks.load(b)  # the filter state needs the blocks in order

    def next(self) -> FtSample:
        """The next RDT record."""
        b, i = divmod(self.j, FT_BLOCK)
        blk = self._load(b)
        raw = blk.counts[i].astype(np.int64)
        self._last, self._have_last = raw, True
        c = raw - self._bias
        s = FtSample(j=self.j, t_s=float(blk.truth["t_s"][i]), t_sent_s=float(blk.sent_s[i]),
                     ft_sequence=int(blk.ft_sequence[i]),
                     counts=(int(c[0]), int(c[1]), int(c[2]), int(c[3]), int(c[4]), int(c[5])),
                     status=int(blk.status[i]), truth=_truth_at(blk.truth, i))
        self.j += 1
        return s


@dataclass(frozen=True, slots=True)
class _FtBlock:
    truth: dict[str, NDArray[np.float64]]
    counts: NDArray[np.int64]
    status: NDArray[np.int64]
    ft_sequence: NDArray[np.int64]
    sent_s: NDArray[np.float64]


def _truth_dict(s: Sampled, z0: float) -> dict[str, NDArray[np.float64]]:
    return {"t_s": s.t_s, "z_true_mm": s.z_tool, "v_true_mm_s": s.v_tool,
            "a_true_mm_s2": s.a_tool, "z_encoder_mm": s.z_motor, "contact_force_n": s.f_obj,
            "depth_true_mm": np.maximum(z0 - s.z_tool, 0.0)}


def _truth(s: Sampled, z0: float) -> TruthArrays:
    return TruthArrays(**_truth_dict(s, z0))


def _truth_at(d: dict[str, NDArray[np.float64]], i: int) -> Truth:
    return Truth(t_s=float(d["t_s"][i]), z_true_mm=float(d["z_true_mm"][i]),
                 v_true_mm_s=float(d["v_true_mm_s"][i]), a_true_mm_s2=float(d["a_true_mm_s2"][i]),
                 z_encoder_mm=float(d["z_encoder_mm"][i]),
                 contact_force_n=float(d["contact_force_n"][i]),
                 depth_true_mm=float(d["depth_true_mm"][i]))


__all__ = ["BLOCK", "EGM_BLOCK", "FT_BLOCK", "REF_BLOCK", "STATUS_SATURATED", "CellModel",
           "EgmStream", "FtStream", "RefStream"]
