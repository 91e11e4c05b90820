"""The socket-free processing node: poses, wrenches, test state, truth → estimates, forces, peaks.

Two stages, each a plain class fed decoded messages in arrival (live) or log-time (replay) order,
returning the messages to publish (dora's node shape; tests feed lists in, get lists out):

- :class:`EstimationNode` (``services/estimator.py``): puts both streams on the common timeline
  (:mod:`loadcomp.processing.timeline`), calibrates and de-filters the force, keeps the tare, and
  once the
  force at a pose's time is known (a wrench at or after it has come) feeds the compliance-
  corrected position z + δ(F) to every estimator → ``estimate/<name>`` (``time_ns`` = τ).
- :class:`CompensationNode` (``services/compensator.py``): the same timeline, calibration and
  tare from the same messages (so the same numbers), delay-matched pairing of every force sample
  with each estimator's estimate for its time → ``force/<name>``; cycle detection on the poses and
  per-compression peaks (reference: ``sim/truth`` or a known spring) → ``peak/<name>``.

:class:`ProcessingNode` chains both in one process (replay, tests); :func:`run_batch` is the
vectorised engine of the same computation over whole recordings (``np.searchsorted`` pairing,
array time maps, the estimators' own streaming ``update`` in a tight loop): it gives exactly the
same numbers as the streaming node whenever no wait bound is hit, checks that from the
timestamps and log order, and says so (``BatchResult.needs_stream``) otherwise.

Determinism: nothing here reads a clock. Every output depends on message timestamps only, except
where one of the three waits runs out — then on arrival order, and flagged:

1. a pose is processed once a wrench at or after its time has come (the force for its compliance
   correction); if a pose more than ``bound`` later comes first, it goes on with the newest
   force and its estimates are flagged ``late``;
2. a force sample at t is released once an estimate for t + D exists; if a wrench more than
   ``bound`` later comes first, it is released with the newest estimate, flagged ``late``;
3. a tare computed at a test start t0 applies from t0 + ``state_wait`` on (the robot is still at
   rest then), so the test-state message may come that much after the forces; later, it is
   counted in ``late_states``.

On an idle machine none of them runs out (the live recording replays to the same bytes).
"""

from __future__ import annotations

import bisect
from collections import deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from google.protobuf.message import Message
from numpy.typing import NDArray

from loadcomp.processing.compensation import (
    Compliance,
    Defilter,
    DelayMatcher,
    LoadCellCalibration,
    TareKeeper,
    TareResult,
    TareSettings,
    calibrate,
    calibrate_batch,
    compensate,
    compensate_batch,
    defilter_batch,
    evaluate_tare,
    interp_batch,
    interp_scalar,
    tare_index,
    tares_batch,
)
from loadcomp.processing.estimation import EstimatorBank, EstimatorConfig
from loadcomp.processing.peaks import (
    Cycle,
    CycleDetector,
    PeakParams,
    PeakValues,
    detect_cycles,
    is_counted,
    peak_of_cycle,
)
from loadcomp.processing.timeline import StreamTimeline, TimelineSpec, timeline_batch
from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.runtime.config import PipelineConfig

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

NEVER = -(1 << 62)
TRUTH_WAIT_NS = 1_000_000_000
"""How long past a cycle the peak stage waits for truth samples before giving up on them."""
MAX_HALF_CYCLE_NS = 2_000_000_000
"""A peak window extends at most this far either side of the bottom."""
PEAK_MARGIN_NS = 200_000_000
"""Samples kept either side of a cycle's fit windows when its peak is computed."""
TRIM_EVERY = 64
"""The compensation node looks at its buffers' lengths every this many peak-stage calls."""
MAX_FORCE_HISTORY = 100_000
"""Force samples the estimation node keeps while no pose is waiting (no robot stream)."""


# =========================================================================== settings
@dataclass(frozen=True)
class NodeSettings:
    """Everything the node computes with (from ``pipeline.yaml`` or a recording's metadata)."""

    ts_s: float = 0.004
    estimators: tuple[EstimatorConfig, ...] = (EstimatorConfig("diff", "diff"),)
    align_clocks: bool = True
    clock_block_s: float = 1.0
    clock_window_blocks: int = 30
    delay_matching: bool = True
    bound_ns: int = 200_000_000
    calibration: LoadCellCalibration = LoadCellCalibration()
    compliance: Compliance | None = None
    tare: TareSettings = TareSettings()
    peaks: PeakParams = PeakParams()
    match_filter_hz: float | None = None  # ablation: low-pass a_est like the load cell instead
    # of inverting the load cell's filter ("compensate like with like"); None: off
    tare_mode: str = "before-start"  # ablation (batch only): "contact-dwell", the study's tare

    @property
    def match_alpha(self) -> float | None:
        """α of the acceleration's matched low-pass (None: off)."""
        if self.match_filter_hz is None:
            return None
        return LoadCellCalibration(filter_hz=self.match_filter_hz,
                                   rate_hz=self.calibration.rate_hz).alpha

    @property
    def egm_spec(self) -> TimelineSpec:
        return TimelineSpec.egm(self.ts_s, align=self.align_clocks, block_s=self.clock_block_s,
                                window_blocks=self.clock_window_blocks)

    @property
    def ft_spec(self) -> TimelineSpec:
        return TimelineSpec.netft(align=self.align_clocks, block_s=self.clock_block_s,
                                  window_blocks=self.clock_window_blocks)

    @classmethod
    def from_config(cls, cfg: PipelineConfig, *,
                    estimators: Sequence[EstimatorConfig] | None = None,
                    base_dir: Path | None = None) -> NodeSettings:
        """Settings from the pipeline config (``calibration_csv`` relative to ``base_dir``)."""
        c, pk = cfg.compensator, cfg.peaks
        gain = c.gain
        compliance: Compliance | None = None
        if c.compliance_table:
            compliance = Compliance.from_table(c.compliance_table)
        elif c.compliance_mm_per_kgf > 0:
            compliance = Compliance.linear(c.compliance_mm_per_kgf)
        if c.calibration_csv is not None:
            from loadcomp.processing.static_test import load_static_csv, spring_rate

            path = c.calibration_csv
            if not path.is_absolute() and base_dir is not None:
                path = base_dir / path
            res = spring_rate(load_static_csv(path))
            gain = res.loadcell_gain
            if compliance is None:
                compliance = Compliance.linear(res.compliance_mm_per_kgf)
        ests = tuple(estimators) if estimators is not None else tuple(
            EstimatorConfig.from_spec(s) for s in cfg.estimator.estimators)
        return cls(
            ts_s=cfg.estimator.ts_s,
            estimators=ests,
            align_clocks=c.align_clocks,
            clock_block_s=c.clock_block_s,
            clock_window_blocks=c.clock_window_blocks,
            delay_matching=c.delay_matching,
            bound_ns=round(c.bound_ms * 1e6),
            calibration=LoadCellCalibration(gain, c.offset_n, c.loadcell_filter_hz,
                                            c.loadcell_rate_hz),
            compliance=compliance,
            tare=TareSettings(
                window_ns=round(c.tare_window_s * 1e9), margin_ns=round(c.tare_margin_s * 1e9),
                apply_after_ns=round(c.state_wait_ms * 1e6), max_std_n=c.tare_max_std_n,
                max_motion_mm=c.tare_max_motion_mm, g_m_s2=c.g_m_s2,
                expected_mass_kg=c.tool_mass_expected_kg,
                mass_tolerance_kg=c.tool_mass_tolerance_kg),
            peaks=PeakParams(
                hysteresis_mm=pk.hysteresis_mm, close_after_ns=round(pk.close_after_s * 1e9),
                fit_half_ns=round(pk.fit_half_window_s * 1e9), count_last=pk.count_last,
                skip_first=pk.skip_first, free_air_threshold_n=pk.free_air_threshold_n,
                spring_rate_n_mm=pk.spring_rate_n_mm, preload_n=pk.preload_n),
        )

    def with_estimators(self, estimators: Sequence[EstimatorConfig]) -> NodeSettings:
        return replace(self, estimators=tuple(estimators))

    def bank(self, *, live: bool) -> EstimatorBank:
        return EstimatorBank.build(self.estimators, self.ts_s, live=live,
                                   delay_matching=self.delay_matching)

    def describe(self) -> dict[str, Any]:
        """JSON-able description (stored in recordings' metadata)."""
        cal, tr, pk = self.calibration, self.tare, self.peaks
        comp = None if self.compliance is None else [
            list(p) for p in zip(self.compliance.forces_n, self.compliance.deflections_mm,
                                 strict=True)]
        return {
            "ts_s": self.ts_s, "estimators": [e.describe() for e in self.estimators],
            "align_clocks": self.align_clocks, "clock_block_s": self.clock_block_s,
            "clock_window_blocks": self.clock_window_blocks,
            "delay_matching": self.delay_matching, "bound_ns": self.bound_ns,
            "calibration": {"gain": cal.gain, "offset_n": cal.offset_n,
                            "filter_hz": cal.filter_hz, "rate_hz": cal.rate_hz},
            "compliance_table": comp,
            "tare": {"window_ns": tr.window_ns, "margin_ns": tr.margin_ns,
                     "apply_after_ns": tr.apply_after_ns, "max_std_n": tr.max_std_n,
                     "max_motion_mm": tr.max_motion_mm, "g_m_s2": tr.g_m_s2,
                     "expected_mass_kg": tr.expected_mass_kg,
                     "mass_tolerance_kg": tr.mass_tolerance_kg},
            "peaks": {"hysteresis_mm": pk.hysteresis_mm, "close_after_ns": pk.close_after_ns,
                      "fit_half_ns": pk.fit_half_ns, "count_last": pk.count_last,
                      "skip_first": pk.skip_first,
                      "free_air_threshold_n": pk.free_air_threshold_n,
                      "spring_rate_n_mm": pk.spring_rate_n_mm, "preload_n": pk.preload_n},
            "match_filter_hz": self.match_filter_hz, "tare_mode": self.tare_mode,
        }

    @classmethod
    def from_description(cls, d: dict[str, Any]) -> NodeSettings:
        """Inverse of :meth:`describe`."""
        cal, tr, pk = d["calibration"], d["tare"], d["peaks"]
        comp = d.get("compliance_table")
        return cls(
            ts_s=float(d["ts_s"]),
            estimators=tuple(EstimatorConfig(e["label"], e["name"],
                                             tuple(sorted(e["params"].items())),
                                             e["delay_samples"]) for e in d["estimators"]),
            align_clocks=bool(d["align_clocks"]), clock_block_s=float(d["clock_block_s"]),
            clock_window_blocks=int(d["clock_window_blocks"]),
            delay_matching=bool(d["delay_matching"]), bound_ns=int(d["bound_ns"]),
            calibration=LoadCellCalibration(cal["gain"], cal["offset_n"], cal["filter_hz"],
                                            cal["rate_hz"]),
            compliance=None if comp is None else Compliance(tuple(float(p[0]) for p in comp),
                                                            tuple(float(p[1]) for p in comp)),
            tare=TareSettings(**tr),
            peaks=PeakParams(**pk),
            match_filter_hz=d.get("match_filter_hz"),
            tare_mode=str(d.get("tare_mode", "before-start")),
        )


# =========================================================================== streaming
@dataclass(slots=True)
class _PendingPose:
    tau: int
    z: float
    seq: int
    source_time_ns: int
    recv_time_ns: int


@dataclass
class NodeCounters:
    """What the node did; the services publish these on their diag topic."""

    poses: int = 0
    wrenches: int = 0
    estimates: int = 0
    forces: int = 0
    peaks: int = 0
    late_poses: int = 0
    late_forces: int = 0
    late_states: int = 0


class _Calibrated:
    """Wrench → (t on the common timeline, F_cal): shared by both stages."""

    __slots__ = ("_def", "cal", "ft")

    def __init__(self, st: NodeSettings) -> None:
        self.ft = StreamTimeline(st.ft_spec)
        self.cal = st.calibration
        self._def = Defilter(st.calibration.alpha)

    def __call__(self, w: pb.Wrench) -> tuple[int, float]:
        t = self.ft.map(w.ft_sequence, w.recv_time_ns)
        return t, calibrate(self._def.step(w.force_n, w.gap_before), self.cal)


def _compliance_z(z: float, f_cal: float, tare: TareResult | None, comp: Compliance | None
                  ) -> float:
    """Estimator input: z + δ(max(F_cal − F_rest, 0)) with a valid tare, else z."""
    if comp is None or tare is None or not tare.ok:
        return z
    return z + comp.delta(max(f_cal - tare.f_rest_n, 0.0))


class EstimationNode:
    """Poses (+ wrenches, test state) → Estimate messages (module docstring)."""

    def __init__(self, st: NodeSettings, *, live: bool = True) -> None:
        if st.tare_mode != "before-start":
            raise ValueError(f"tare_mode {st.tare_mode!r} is an offline ablation only")
        self.st = st
        self.bank = st.bank(live=live)
        if not all(self.bank.causal(n) for n in self.bank.names):
            raise ValueError("the streaming node runs causal estimators only; use run_batch")
        self.egm = StreamTimeline(st.egm_spec)
        self.force = _Calibrated(st)
        self.tare = TareKeeper(st.tare)
        self._wt: deque[int] = deque()
        self._wf: deque[float] = deque()
        self._w_last = NEVER
        self._p_last = NEVER
        self._pending: deque[_PendingPose] = deque()
        self._tau_done = NEVER
        self.counters = NodeCounters()
        self._delay_s = self.bank.delays_s

    def on_wrench(self, w: pb.Wrench) -> list[pb.Estimate]:
        t, f = self.force(w)
        wt, wf = self._wt, self._wf
        wt.append(t)
        wf.append(f)
        self._w_last = t
        self.counters.wrenches += 1
        self.tare.add_force(t, f)
        out = self._process()
        # forget forces no pending or future pose can need (the poses come in time order)
        while len(wt) > 2 and wt[1] <= self._tau_done:
            wt.popleft()
            wf.popleft()
        if len(wt) > MAX_FORCE_HISTORY and not self._pending:
            for _ in range(len(wt) - 2):
                wt.popleft()
                wf.popleft()
        return out

    def on_pose(self, p: pb.Pose) -> list[pb.Estimate]:
        tau = self.egm.map(p.seq, p.recv_time_ns)
        self._p_last = tau
        self.counters.poses += 1
        self.tare.add_pose(tau, p.z_mm)
        self._pending.append(_PendingPose(tau, p.z_mm, p.seq, p.source_time_ns,
                                          p.recv_time_ns))
        return self._process()

    def on_test_state(self, s: pb.TestState) -> None:
        self.tare.on_running(s.recv_time_ns, s.running, max(self._w_last, self._p_last))
        self.counters.late_states = self.tare.late_states

    def _process(self) -> list[pb.Estimate]:
        out: list[pb.Estimate] = []
        pend = self._pending
        wt, wf = self._wt, self._wf
        while pend:
            p = pend[0]
            late = False
            tare = self.tare.at(p.tau)
            # only a pose inside a tared test needs the force at its time (compliance); the others
            # (e.g. before the first test, while the force stream is still starting) never wait
            needs_force = self.st.compliance is not None and tare is not None and tare.ok
            if needs_force and p.tau > self._w_last:
                if pend[-1].tau - p.tau <= self.st.bound_ns:
                    break
                late = True
                self.counters.late_poses += 1
            pend.popleft()
            self._tau_done = p.tau
            while len(wt) >= 2 and wt[1] <= p.tau:
                wt.popleft()
                wf.popleft()
            if needs_force and wt:
                j = 0 if wt[0] <= p.tau else -1
                f = interp_scalar(p.tau, wt, wf, j)
                zc = _compliance_z(p.z, f, tare, self.st.compliance)
            else:
                zc = p.z
            for name, pp, vv, aa in self.bank.update(p.tau, zc):
                out.append(pb.Estimate(
                    estimator=name, seq=p.seq, source_time_ns=p.source_time_ns,
                    recv_time_ns=p.recv_time_ns, p_mm=pp, v_mm_s=vv, a_mm_s2=aa,
                    delay_s=self._delay_s[name], causal=True, time_ns=p.tau, z_corr_mm=zc,
                    late=late))
        self.counters.estimates += len(out)
        return out


@dataclass
class _Annotated:
    """A cycle with its test numbering."""

    cycle: Cycle
    number: int
    step: int
    cycle_in_step: int
    counted: bool


class _TestBook:
    """Test-state history → numbering of cycles (per test, per procedure step)."""

    def __init__(self, p: PeakParams) -> None:
        self.p = p
        self.states: list[tuple[int, bool, int, int]] = []  # (t, running, step, count)
        self._test_start: int | None = None
        self._number = 0
        self._step: int | None = None
        self._in_step = 0

    def add(self, t: int, running: bool, step: int, count: int) -> None:
        self.states.append((t, running, step, count))

    def annotate(self, c: Cycle) -> _Annotated | None:
        t = c.t_bottom
        cur = None
        start = None
        prev_running = False
        for s in self.states:
            if s[0] > t:
                break
            if s[1] and not prev_running:
                start = s[0]
            prev_running = s[1]
            cur = s
        if cur is None or not cur[1] or start is None:
            return None
        if start != self._test_start:
            self._test_start = start
            self._number = 0
            self._step = None
            self._in_step = 0
        self._number += 1
        if cur[2] >= 0:  # step -1: before the first step (approach); the count carries on
            if self._step is not None and cur[2] != self._step:
                self._in_step = 0
            self._step = cur[2]
        self._in_step += 1
        return _Annotated(c, self._number, cur[2], self._in_step,
                          is_counted(self._in_step, cur[3], self.p))


def _window(c: Cycle) -> tuple[int, int]:
    return (max(c.t_top0, c.t_bottom - MAX_HALF_CYCLE_NS),
            min(c.t_top1, c.t_bottom + MAX_HALF_CYCLE_NS))


def _clip(c: Cycle) -> Cycle:
    lo, hi = _window(c)
    return replace(c, t_top0=lo, t_top1=hi)


def _inside(t: list[int], lo: int, hi: int) -> slice:
    """The slice of the sorted times ``t`` inside [lo, hi]."""
    return slice(bisect.bisect_left(t, lo), bisect.bisect_right(t, hi))


def _peak_message(name: str, causal: bool, a: _Annotated, v: PeakValues, src: int, recv: int
                  ) -> pb.Peak:
    m = pb.Peak(estimator=name, cycle=a.number, source_time_ns=src, recv_time_ns=recv,
                raw_peak_force_n=v.raw_peak_n, peak_force_n=v.peak_n, depth_mm=v.depth_mm,
                counted=a.counted, time_ns=v.t_peak, free_air=v.free_air, step=a.step,
                cycle_in_step=a.cycle_in_step, causal=causal)
    if v.reference_n is not None:
        m.reference_force_n = v.reference_n
    return m


class _PeakStage:
    """Released forces of one estimator → Peak messages of the annotated cycles."""

    def __init__(self, name: str, causal: bool) -> None:
        self.name = name
        self.causal = causal
        self.t: list[int] = []
        self.f_mes: list[float] = []
        self.f_comp: list[float] = []
        self.src: list[int] = []
        self.recv: list[int] = []
        self.cycles: deque[_Annotated] = deque()

    def add(self, t: int, f_mes: float, f_comp: float, src: int, recv: int) -> None:
        self.t.append(t)
        self.f_mes.append(f_mes)
        self.f_comp.append(f_comp)
        self.src.append(src)
        self.recv.append(recv)

    def trim(self, keep_from: int) -> None:
        t = self.t
        if len(t) < 4096 or t[len(t) // 2] >= keep_from:
            return
        k = 0
        while k < len(t) and t[k] < keep_from:
            k += 1
        for lst in (self.t, self.f_mes, self.f_comp, self.src, self.recv):
            del lst[:k]


class CompensationNode:
    """Wrenches + estimates (+ poses, test state, truth) → Force and Peak messages."""

    def __init__(self, st: NodeSettings, *, live: bool = True) -> None:
        if st.tare_mode != "before-start":
            raise ValueError(f"tare_mode {st.tare_mode!r} is an offline ablation only")
        self.st = st
        bank = st.bank(live=live)
        self.names = bank.names
        self.force = _Calibrated(st)
        self.egm = StreamTimeline(st.egm_spec)
        self.tare = TareKeeper(st.tare)
        self.matchers = {n: DelayMatcher(n, d, st.bound_ns) for n, d in bank.delays_ns().items()}
        self._causal = {n: bank.causal(n) for n in self.names}
        self._w_last = NEVER
        self._p_last = NEVER
        self._alpha = st.match_alpha
        self._af: dict[str, float | None] = {n: None for n in self.names}
        # peaks
        self.detector = CycleDetector(st.peaks.hysteresis_mm, st.peaks.close_after_ns)
        self.book = _TestBook(st.peaks)
        self.stages = {n: _PeakStage(n, self._causal[n]) for n in self.names}
        self._zt: list[int] = []
        self._zz: list[float] = []
        self._rt: list[int] = []
        self._rf: list[float] = []
        self._trim_calls = 0
        self.counters = NodeCounters()

    # -- inputs ----------------------------------------------------------------------------
    def on_wrench(self, w: pb.Wrench) -> list[Message]:
        t, f = self.force(w)
        self._w_last = t
        self.counters.wrenches += 1
        self.tare.add_force(t, f)
        rec = (w.seq, w.source_time_ns, w.recv_time_ns, t, f)
        for m in self.matchers.values():
            m.add_force(t, rec)
        return self._release(t)

    def on_estimate(self, e: pb.Estimate) -> list[Message]:
        m = self.matchers.get(e.estimator)
        if m is None:
            return []
        m.add_estimate(e.time_ns if e.time_ns else e.recv_time_ns, e.a_mm_s2)
        return self._release(None, only=e.estimator)

    def on_pose(self, p: pb.Pose) -> list[Message]:
        tau = self.egm.map(p.seq, p.recv_time_ns)
        self._p_last = tau
        self.counters.poses += 1
        self.tare.add_pose(tau, p.z_mm)
        self._zt.append(tau)
        self._zz.append(p.z_mm)
        c = self.detector.update(tau, p.z_mm)
        if c is not None:
            a = self.book.annotate(c)
            if a is not None:
                a = _Annotated(_clip(a.cycle), a.number, a.step, a.cycle_in_step, a.counted)
                for s in self.stages.values():
                    s.cycles.append(a)
        return self._peaks()

    def on_test_state(self, s: pb.TestState) -> None:
        self.tare.on_running(s.recv_time_ns, s.running, max(self._w_last, self._p_last))
        self.counters.late_states = self.tare.late_states
        self.book.add(s.recv_time_ns, s.running, s.step, s.count)

    def on_truth(self, tr: pb.Truth) -> list[Message]:
        if self._rt and tr.recv_time_ns <= self._rt[-1]:
            return []
        self._rt.append(tr.recv_time_ns)
        self._rf.append(tr.contact_force_n)
        return self._peaks()

    # -- pairing ---------------------------------------------------------------------------
    def _release(self, newest: int | None, only: str | None = None) -> list[Message]:
        out: list[Message] = []
        names = (only,) if only is not None else self.names
        for name in names:
            m = self.matchers[name]
            rel = m.ready(newest)
            if not rel:
                continue
            stage = self.stages[name]
            for rec, t, a, late in rel:
                seq, src, recv, _t, f_cal = rec
                if self._alpha is not None:
                    prev = self._af[name]
                    a = a if prev is None else prev + self._alpha * (a - prev)
                    self._af[name] = a
                tare = self.tare.at(t)
                if tare is not None and tare.ok:
                    f_mes = f_cal - tare.f_rest_n
                    msg = pb.Force(estimator=name, seq=seq, source_time_ns=src,
                                   recv_time_ns=recv, a_mm_s2=a, late=late, time_ns=t,
                                   fz_cal_n=f_cal, fz_mes_n=f_mes,
                                   fz_comp_n=compensate(f_mes, a, tare.m_tool_kg),
                                   m_tool_kg=tare.m_tool_kg, tared=True)
                else:
                    msg = pb.Force(estimator=name, seq=seq, source_time_ns=src,
                                   recv_time_ns=recv, a_mm_s2=a, late=late, time_ns=t,
                                   fz_cal_n=f_cal, fz_mes_n=f_cal, fz_comp_n=f_cal)
                stage.add(t, msg.fz_mes_n, msg.fz_comp_n, src, recv)
                out.append(msg)
            self.counters.late_forces = sum(mm.late for mm in self.matchers.values())
        self.counters.forces += len(out)
        if out:
            out.extend(self._peaks())
        return out

    # -- peaks -----------------------------------------------------------------------------
    def _peaks(self) -> list[Message]:
        out: list[Message] = []
        half = self.st.peaks.fit_half_ns
        for stage in self.stages.values():
            while stage.cycles and stage.t:
                a = stage.cycles[0]
                end = a.cycle.t_top1 + half
                wm = stage.t[-1]
                if wm < end:
                    break
                use_truth = bool(self._rt)
                if use_truth and self._rt[-1] < end:
                    if wm <= end + TRUTH_WAIT_NS:
                        break
                    use_truth = False
                stage.cycles.popleft()
                msg = self._peak(stage, a, use_truth)
                if msg is not None:
                    out.append(msg)
        self.counters.peaks += len(out)
        self._trim()
        return out

    def _peak(self, stage: _PeakStage, a: _Annotated, use_truth: bool) -> pb.Peak | None:
        # only the samples around the cycle become arrays (every fit looks within the cycle
        # ± fit_half; the margin keeps the neighbours interpolation needs)
        lo = a.cycle.t_top0 - self.st.peaks.fit_half_ns - PEAK_MARGIN_NS
        hi = a.cycle.t_top1 + self.st.peaks.fit_half_ns + PEAK_MARGIN_NS
        f, z, r = _inside(stage.t, lo, hi), _inside(self._zt, lo, hi), _inside(self._rt, lo, hi)
        v = peak_of_cycle(
            a.cycle, self.st.peaks, self.st.compliance, np.array(stage.t[f], dtype=np.int64),
            np.array(stage.f_mes[f]), np.array(stage.f_comp[f]),
            np.array(self._zt[z], dtype=np.int64), np.array(self._zz[z]),
            np.array(self._rt[r], dtype=np.int64) if use_truth else None,
            np.array(self._rf[r]) if use_truth else None)
        if v is None:
            return None
        k = min(bisect.bisect_left(stage.t, v.t_peak), len(stage.t) - 1)
        return _peak_message(stage.name, stage.causal, a, v, stage.src[k], stage.recv[k])

    def _trim(self) -> None:
        self._trim_calls += 1
        if self._trim_calls % TRIM_EVERY:
            return  # the buffers are trimmed in halves: looking every few calls is enough
        keep = self.detector_earliest() - MAX_HALF_CYCLE_NS - 2 * self.st.peaks.fit_half_ns
        for s in self.stages.values():
            if s.cycles:
                keep_s = min(keep, s.cycles[0].cycle.t_top0 - self.st.peaks.fit_half_ns)
            else:
                keep_s = keep
            s.trim(keep_s)
        oldest = min([keep] + [s.cycles[0].cycle.t_top0 for s in self.stages.values()
                               if s.cycles]) - self.st.peaks.fit_half_ns - 1_000_000_000
        for t, v in ((self._zt, self._zz), (self._rt, self._rf)):
            if len(t) > 8192 and t[len(t) // 2] < oldest:
                k = int(np.searchsorted(np.array(t, dtype=np.int64), oldest))
                del t[:k]
                del v[:k]

    def detector_earliest(self) -> int:
        """Earliest time a cycle still to be detected could have its bottom."""
        d = self.detector
        cands = [self._p_last]
        if d._bottom is not None:
            cands.append(d._bottom[0])
        if not d._up:
            cands.append(d._lo[0])
        return min(cands)


class ProcessingNode:
    """Both stages in one process, as live but without sockets: replay and tests.

    ``on_message(topic_kind, msg)`` with kind ``pose``/``wrench``/``state``/``truth`` returns the
    outputs in the order the live services would publish them.
    """

    def __init__(self, st: NodeSettings) -> None:
        self.st = st
        self.est = EstimationNode(st, live=False)
        self.comp = CompensationNode(st, live=False)

    def on_pose(self, p: pb.Pose) -> list[Message]:
        out: list[Message] = []
        ests = self.est.on_pose(p)
        out.extend(ests)
        out.extend(self.comp.on_pose(p))
        for e in ests:
            out.extend(self.comp.on_estimate(e))
        return out

    def on_wrench(self, w: pb.Wrench) -> list[Message]:
        out: list[Message] = []
        ests = self.est.on_wrench(w)
        out.extend(ests)
        out.extend(self.comp.on_wrench(w))
        for e in ests:
            out.extend(self.comp.on_estimate(e))
        return out

    def on_test_state(self, s: pb.TestState) -> list[Message]:
        self.est.on_test_state(s)
        self.comp.on_test_state(s)
        return []

    def on_truth(self, tr: pb.Truth) -> list[Message]:
        return self.comp.on_truth(tr)

    def feed(self, messages: Iterable[tuple[str, Message]]) -> list[Message]:
        out: list[Message] = []
        handlers = {"pose": self.on_pose, "wrench": self.on_wrench,
                    "state": self.on_test_state, "truth": self.on_truth}
        for kind, msg in messages:
            h = handlers.get(kind)
            if h is not None:
                out.extend(h(msg))  # type: ignore[operator]
        return out

    @property
    def counters(self) -> NodeCounters:
        c = NodeCounters(**{k: getattr(self.comp.counters, k) for k in
                            ("poses", "wrenches", "forces", "peaks", "late_forces")})
        c.estimates = self.est.counters.estimates
        c.late_poses = self.est.counters.late_poses
        c.late_states = max(self.est.counters.late_states, self.comp.counters.late_states)
        return c


# =========================================================================== batch
@dataclass
class PoseColumns:
    """Pose messages in log order (arrays of equal length)."""

    seq: IntArray
    source_time_ns: IntArray
    recv_time_ns: IntArray
    z_mm: FloatArray
    log_index: IntArray

    def __len__(self) -> int:
        return len(self.seq)


@dataclass
class WrenchColumns:
    seq: IntArray
    source_time_ns: IntArray
    recv_time_ns: IntArray
    ft_sequence: IntArray
    force_n: FloatArray
    gap_before: IntArray
    log_index: IntArray

    def __len__(self) -> int:
        return len(self.seq)


@dataclass
class TruthColumns:
    recv_time_ns: IntArray
    contact_force_n: FloatArray
    log_index: IntArray

    def __len__(self) -> int:
        return len(self.recv_time_ns)


@dataclass
class InputStreams:
    """The raw inputs of a session in log order (``log_index``: position in the merged log)."""

    pose: PoseColumns
    wrench: WrenchColumns
    truth: TruthColumns | None
    states: list[tuple[int, pb.TestState]]  # (log index, message)


@dataclass
class EstimateColumns:
    index: IntArray  # into PoseColumns
    time_ns: IntArray
    z_corr_mm: FloatArray
    p_mm: FloatArray
    v_mm_s: FloatArray
    a_mm_s2: FloatArray
    delay_s: float
    causal: bool
    late: BoolArray


@dataclass
class ForceColumns:
    index: IntArray  # into WrenchColumns
    time_ns: IntArray
    fz_cal_n: FloatArray
    fz_mes_n: FloatArray
    fz_comp_n: FloatArray
    a_mm_s2: FloatArray
    m_tool_kg: FloatArray
    tared: BoolArray


@dataclass
class BatchResult:
    """Outputs of :func:`run_batch` per estimator, plus what the node learned on the way."""

    settings: NodeSettings
    pose_time_ns: IntArray
    wrench_time_ns: IntArray
    f_cal_n: FloatArray
    tares: list[TareResult]
    estimates: dict[str, EstimateColumns]
    forces: dict[str, ForceColumns]
    peaks: dict[str, list[pb.Peak]]
    needs_stream: bool = False
    reasons: list[str] = field(default_factory=list)


def _first_ge(sorted_t: IntArray, x: IntArray | int) -> Any:
    return np.searchsorted(sorted_t, x, side="left")


def _contact_dwell_tare(pose_t: IntArray, z: FloatArray, t_w: IntArray, f_cal: FloatArray,
                        st: NodeSettings, cycles: list[Cycle], t0: int) -> TareResult | None:
    """The study's tare (ablation): the last 0.2 s at rest at the contact zero point before the
    first compression after ``t0``, i.e. with the preload on."""
    first = next((c for c in cycles if c.t_bottom > t0), None)
    if first is None:
        return None
    z_ref = first.z_ref
    sel = np.flatnonzero((pose_t >= first.t_top0) & (pose_t <= first.t_bottom)
                         & (np.abs(z - z_ref) < 0.02))
    if len(sel) < 10:
        return None
    end = int(pose_t[sel[-1]])
    start = end - 200_000_000
    fi = np.flatnonzero((t_w >= start) & (t_w < end))
    zi = np.flatnonzero((pose_t >= start) & (pose_t < end))
    tr = replace(st.tare, apply_after_ns=0)
    res = evaluate_tare(end, f_cal[fi].tolist(), z[zi].tolist(), tr)
    return replace(res, t0_ns=t0, t_apply_ns=t0 + st.tare.apply_after_ns)


def run_batch(inp: InputStreams, st: NodeSettings, *, jobs: int = 1) -> BatchResult:
    """The node's computation over whole arrays (module docstring); ``jobs``: processes for
    the estimators of long recordings."""
    pose, wr = inp.pose, inp.wrench
    reasons: list[str] = []
    bank = st.bank(live=False)
    # 1. timelines, calibration
    tau = timeline_batch(st.egm_spec, pose.seq, pose.recv_time_ns)
    t_w = timeline_batch(st.ft_spec, wr.ft_sequence, wr.recv_time_ns)
    f_cal = calibrate_batch(defilter_batch(wr.force_n, wr.gap_before, st.calibration.alpha),
                            st.calibration)
    nw, npz = len(t_w), len(tau)
    # prefix max of the newest force/pose time in log order (for arrival-order checks)
    lw, lp = wr.log_index, pose.log_index
    # 2. test states → tares
    starts: list[int] = []
    running = False
    for li, s in inp.states:
        if s.running and not running:
            kw = int(np.searchsorted(lw, li))
            kp = int(np.searchsorted(lp, li))
            horizon = max(int(t_w[kw - 1]) if kw else NEVER, int(tau[kp - 1]) if kp else NEVER)
            if horizon >= s.recv_time_ns + st.tare.apply_after_ns:
                reasons.append(f"test-state at {s.recv_time_ns} arrived after state_wait")
            starts.append(s.recv_time_ns)
        running = s.running
    resolved = [t0 for t0 in starts if nw and npz and t_w[-1] >= t0 - st.tare.margin_ns
                and tau[-1] >= t0 - st.tare.margin_ns]
    if st.tare_mode == "contact-dwell":
        cyc = detect_cycles(tau, pose.z_mm, st.peaks.hysteresis_mm, st.peaks.close_after_ns)
        tares = [r for r in (_contact_dwell_tare(tau, pose.z_mm, t_w, f_cal, st, cyc, t0)
                             for t0 in resolved) if r is not None]
    else:
        tares = tares_batch(resolved, t_w, f_cal, tau, pose.z_mm, st.tare)
    # 3. which poses are processed, when (log index), and late: a pose is processed once a
    #    wrench at or after it has come, or — late — once a pose more than the bound after it
    #    has come first (the streaming node's rule, emulated from the log order)
    #    Only poses inside a tared test wait for their force (the others are released on arrival);
    #    releases are in pose order, so a pose is never released before the one ahead of it.
    big = np.iinfo(np.int64).max
    if st.compliance is not None and tares:
        ti_all = tare_index(tares, tau)
        ok_all = np.array([r.ok for r in tares])
        needs = (ti_all >= 0) & ok_all[np.maximum(ti_all, 0)]
    else:
        needs = np.zeros(npz, dtype=bool)
    cover = _first_ge(t_w, tau) if nw else np.zeros(npz, dtype=np.int64)
    cover_log = np.where(cover < nw, lw[np.minimum(cover, max(nw - 1, 0))], big) if nw else \
        np.full(npz, big, dtype=np.int64)
    later = np.searchsorted(tau, tau + st.bound_ns, side="right")
    later_log = np.where(later < npz, lp[np.minimum(later, max(npz - 1, 0))], big)
    late_p = needs & (later_log < cover_log)
    processed = ~needs | (cover_log < big) | late_p
    proc_idx = np.flatnonzero(processed).astype(np.int64)
    nproc = len(proc_idx)
    tp = tau[proc_idx]
    zp = pose.z_mm[proc_idx]
    late_e = late_p[proc_idx]
    own = np.where(~needs, lp, np.where(late_p, later_log, np.maximum(lp, cover_log)))
    avail = np.maximum.accumulate(own[proc_idx]) if nproc else own[proc_idx]
    if st.compliance is not None and tares and nproc:
        fp = interp_batch(tp, t_w, f_cal)
        ti = tare_index(tares, tp)
        ok = np.array([r.ok for r in tares])
        rest = np.array([r.f_rest_n for r in tares])
        use = (ti >= 0) & ok[np.maximum(ti, 0)]
        if np.any(use & late_e):
            reasons.append("a pose in a test waited longer than the bound for its force")
        fm = np.maximum(fp - rest[np.maximum(ti, 0)], 0.0)
        zc = np.where(use, zp + st.compliance.delta_batch(fm), zp)
    else:
        zc = zp.copy()
    outs = bank.batch_outputs(tp, zc, jobs=jobs)
    estimates: dict[str, EstimateColumns] = {}
    for name in bank.names:
        p_, v_, a_ = outs[name]
        estimates[name] = EstimateColumns(proc_idx, tp, zc, p_, v_, a_, bank.delays_s[name],
                                          bank.causal(name), late_e)
    # 4. pairing
    ti_w = tare_index(tares, t_w) if tares else np.full(nw, -1, dtype=np.int64)
    ok_t = np.array([r.ok for r in tares] + [False])
    rest_t = np.array([r.f_rest_n for r in tares] + [0.0])
    mass_t = np.array([r.m_tool_kg for r in tares] + [0.0])
    tared = (ti_w >= 0) & ok_t[ti_w]
    f_mes = np.where(tared, f_cal - rest_t[ti_w], f_cal)
    m_w = np.where(tared, mass_t[ti_w], 0.0)
    forces: dict[str, ForceColumns] = {}
    after_bound = np.searchsorted(t_w, t_w + st.bound_ns, side="right")
    alpha = st.match_alpha
    for name, dns in bank.delays_ns().items():
        target = t_w + np.int64(dns)
        e = _first_ge(tp, target)
        has = e < nproc
        has_b = after_bound < nw
        b_log = lw[np.minimum(after_bound, nw - 1)]
        e_log = avail[np.minimum(e, max(nproc - 1, 0))] if nproc else np.zeros(nw, np.int64)
        late = has_b & (~has | (e_log >= b_log))
        if np.any(late):
            reasons.append(f"{name}: {int(late.sum())} force samples would be released late")
        keep = np.flatnonzero(has & ~late)
        a = interp_batch(target[keep], tp, outs[name][2]) if nproc else np.zeros(0)
        if alpha is not None and len(a):
            af = a.tolist()
            for i in range(1, len(af)):
                af[i] = af[i - 1] + alpha * (af[i] - af[i - 1])
            a = np.array(af)
        fm = f_mes[keep]
        comp = np.where(tared[keep], compensate_batch(fm, a, m_w[keep]), fm)
        forces[name] = ForceColumns(keep.astype(np.int64), t_w[keep], f_cal[keep], fm, comp, a,
                                    m_w[keep], tared[keep])
    # 5. peaks
    peaks = _batch_peaks(inp, st, bank, tau, forces, wr)
    return BatchResult(st, tau, t_w, f_cal, tares, estimates, forces, peaks,
                       needs_stream=bool(reasons), reasons=reasons)


def _batch_peaks(inp: InputStreams, st: NodeSettings, bank: EstimatorBank, tau: IntArray,
                 forces: dict[str, ForceColumns], wr: WrenchColumns) -> dict[str, list[pb.Peak]]:
    pk = st.peaks
    cycles = detect_cycles(tau, inp.pose.z_mm, pk.hysteresis_mm, pk.close_after_ns)
    book = _TestBook(pk)
    for _li, s in inp.states:
        book.add(s.recv_time_ns, s.running, s.step, s.count)
    ann = []
    for c in cycles:
        a = book.annotate(c)
        if a is not None:
            ann.append(_Annotated(_clip(a.cycle), a.number, a.step, a.cycle_in_step, a.counted))
    truth = inp.truth
    t_r = f_r = None
    if truth is not None and len(truth):
        order_ok = np.concatenate([[True], truth.recv_time_ns[1:] > np.maximum.accumulate(
            truth.recv_time_ns)[:-1]])
        t_r = truth.recv_time_ns[order_ok]
        f_r = truth.contact_force_n[order_ok]
    out: dict[str, list[pb.Peak]] = {}
    caches: list[dict[str, Any]] = [{} for _ in ann]
    for name in bank.names:
        fc = forces[name]
        res: list[pb.Peak] = []
        if len(fc.time_ns):
            wm = int(fc.time_ns[-1])
            for a, cache in zip(ann, caches, strict=True):
                end = a.cycle.t_top1 + pk.fit_half_ns
                if wm < end:
                    break
                use_truth = t_r is not None and len(t_r) > 0
                if use_truth and t_r is not None and int(t_r[-1]) < end:
                    use_truth = False
                cache = cache if use_truth else {}
                v = peak_of_cycle(a.cycle, pk, st.compliance, fc.time_ns, fc.fz_mes_n,
                                  fc.fz_comp_n, tau, inp.pose.z_mm,
                                  t_r if use_truth else None, f_r if use_truth else None, cache)
                if v is None:
                    continue
                k = min(int(np.searchsorted(fc.time_ns, v.t_peak)), len(fc.time_ns) - 1)
                wi = int(fc.index[k])
                res.append(_peak_message(name, bank.causal(name), a, v,
                                         int(wr.source_time_ns[wi]), int(wr.recv_time_ns[wi])))
        out[name] = res
    return out


__all__ = [
    "BatchResult",
    "CompensationNode",
    "EstimateColumns",
    "EstimationNode",
    "ForceColumns",
    "InputStreams",
    "NodeCounters",
    "NodeSettings",
    "PoseColumns",
    "ProcessingNode",
    "TruthColumns",
    "WrenchColumns",
    "run_batch",
]
