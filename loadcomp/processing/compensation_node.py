"""The compensation stage of the node (:mod:`loadcomp.processing.node`): wrenches + estimates
(+ poses, test state, reference) → compensated forces and peaks (``services/compensator.py``)."""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
from numpy.typing import NDArray

from loadcomp.processing.arrays import Columns
from loadcomp.processing.counters import NodeCounters
from loadcomp.processing.front import ForceFront
from loadcomp.processing.loadcell import step_ticks
from loadcomp.processing.pairing import DelayMatcher, compensate
from loadcomp.processing.peak_stage import CONFIG, LATE, LATE_ESTIMATE, UNTARED, PeakStage
from loadcomp.processing.settings import NodeSettings
from loadcomp.processing.streams import EstimateChunk, ForceChunk, Output, PoseChunk, WrenchChunk
from loadcomp.processing.timeline import FT_CLOCK_HZ, StreamTimeline
from loadcomp.proto import loadcomp_pb2 as pb

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]

NEVER = -(1 << 62)


class CompensationNode:
    """Wrenches + estimates (+ poses, test state, reference) → force chunks and Peaks
    (:mod:`loadcomp.processing.node`)."""

    def __init__(self, st: NodeSettings, *, live: bool = True) -> None:
        self.st = st
        bank = st.bank(live=live)
        self.names = bank.names
        self._causal = {n: bank.causal(n) for n in self.names}
        self.force = ForceFront(st)
        self.egm = StreamTimeline(st.egm_spec)
        self.tare = st.tare_keeper()
        self.matchers = {n: DelayMatcher(n, d, st.bound_ns, stall=self._causal[n])
                         for n, d in bank.delays_ns().items()}
        self._f = Columns({"seq": np.int64, "src": np.int64, "recv": np.int64, "t": np.int64,
                           "f": np.float64, "flags": np.int64, "ticks": np.int64})
        self._cursor = dict.fromkeys(self.names, 0)
        self._w_last = NEVER
        self._p_last = NEVER
        self._w_recv = NEVER
        self._ft_prev: int | None = None
        self._match_k = (None if st.match_filter_hz is None
                         else -2.0 * math.pi * st.match_filter_hz / FT_CLOCK_HZ)
        self._af: dict[str, float | None] = dict.fromkeys(self.names)
        self.peaks = PeakStage(st.peaks, st.compliance, self._causal)
        self.counters = NodeCounters()

    # -- inputs ----------------------------------------------------------------------------
    def on_wrenches(self, w: WrenchChunk) -> list[Output]:
        if len(w) == 0:
            return []
        t, f, flags = self.force(w)
        self._w_last = int(t[-1])
        self._w_recv = max(self._w_recv, int(w.recv_time_ns[-1]))
        self.counters.wrenches += len(w)
        self.tare.add_forces(t, f)
        self._f.append({"seq": w.seq, "src": w.source_time_ns, "recv": w.recv_time_ns, "t": t,
                        "f": f, "flags": flags, "ticks": step_ticks(w.ft_sequence, self._ft_prev)})
        self._ft_prev = int(w.ft_sequence[-1])
        return self._release(self.names)

    def on_estimates(self, *chunks: EstimateChunk) -> list[Output]:
        """Estimates of one or several estimators (one chunk each, as one message carries them):
        all taken, then the forces they decide released in the chunks' order — the same
        outputs as one call per chunk, with the release's fixed cost paid once."""
        names = []
        for e in chunks:
            m = self.matchers.get(e.estimator)
            if m is None or len(e) == 0:
                continue
            m.add_estimates(e.time_ns, e.a_mm_s2, e.recv_time_ns, e.late)
            names.append(e.estimator)
        return self._release(names) if names else []

    def on_poses(self, p: PoseChunk) -> list[Output]:
        if len(p) == 0:
            return []
        tau = self.egm.map(p.seq, p.recv_time_ns)
        self._p_last = int(tau[-1])
        self.counters.poses += len(p)
        self.tare.add_poses(tau, p.z_mm)
        out: list[Output] = list(self.peaks.add_poses(tau, p.z_mm, p.flags))
        if self.st.tare_mode == "contact-dwell":  # a tare may have resolved: forces waited
            out.extend(self._release(self.names))
        self.counters.peaks = self.peaks.peaks
        return out

    def on_test_state(self, s: pb.TestState) -> None:
        self.tare.on_running(s.recv_time_ns, s.running, max(self._w_last, self._p_last))
        self.counters.late_states = self.tare.late_states
        self.peaks.add_state(s)

    def on_box(self, m: pb.NetFtConfig) -> None:
        self.force.on_box(m)

    def on_reference(self, t: IntArray, f_n: FloatArray) -> list[Output]:
        """Reference force samples (the simulator's truth), host ns and N."""
        out: list[Output] = list(self.peaks.add_reference(t, f_n))
        self.counters.peaks = self.peaks.peaks
        return out

    # -- pairing ---------------------------------------------------------------------------
    def _release(self, names: Iterable[str]) -> list[Output]:
        out: list[Output] = []
        pending = self.tare.pending_from()
        for name in names:
            rel = self._release_one(name, pending)
            if rel is None:
                continue
            chunk, flags = rel
            out.append(chunk)
            out.extend(self.peaks.add_forces(name, {
                "t": chunk.time_ns, "f_mes": chunk.fz_mes_n, "f_comp": chunk.fz_comp_n,
                "src": chunk.source_time_ns, "recv": chunk.recv_time_ns, "flags": flags}))
        self.counters.peaks = self.peaks.peaks
        base = min(self._cursor.values(), default=self._f.end)
        if base - self._f.base > 4096:
            self._f.keep_from(base)
        self.counters.late_forces = sum(m.late for m in self.matchers.values())
        return out

    def _release_one(self, name: str, pending: int | None
                     ) -> tuple[ForceChunk, IntArray] | None:
        """Estimator ``name``'s newly decided force samples and their peak-stage flags."""
        a0 = self._cursor[name] - self._f.base
        t = self._f.col("t")[a0:]
        if pending is not None:
            t = t[:int(np.searchsorted(t, pending, side="left"))]
        if len(t) == 0:
            return None
        recv = self._f.col("recv")[a0:a0 + len(t)]
        matcher = self.matchers[name]
        if not matcher.can_decide(int(t[0]), int(recv[0]), self._w_recv):
            return None  # nothing to decide yet (most calls: new wrenches, no estimate for them)
        m, a, late, used_late = matcher.decide(t, recv, self._w_recv)
        if m == 0:
            return None
        sl = slice(a0, a0 + m)
        self._cursor[name] += m
        a = self._matched(name, a, self._f.col("ticks")[sl])
        tt = t[:m].copy()
        f_cal = self._f.col("f")[sl].copy()
        ok, rest, mass = self.tare.columns(tt)
        flags_in = self._f.col("flags")[sl]
        ok &= (flags_in & CONFIG) == 0  # refused: the box differs from the configuration
        f_mes = np.where(ok, f_cal - rest, f_cal)
        mass = np.where(ok, mass, 0.0)
        comp = np.where(ok, compensate(f_mes, a, mass), f_mes)
        flags = (flags_in | np.where(late, LATE, 0)
                 | np.where(ok, 0, UNTARED) | np.where(used_late, LATE_ESTIMATE, 0)
                 ).astype(np.int64)
        self.counters.forces += m
        return ForceChunk(name, self._f.col("seq")[sl].copy(), self._f.col("src")[sl].copy(),
                          self._f.col("recv")[sl].copy(), tt, f_cal, f_mes, comp, a, mass, ok,
                          late), flags

    def _matched(self, name: str, a: FloatArray, ticks: IntArray) -> FloatArray:
        """The ablation "filter like with like": a_est through a first-order low-pass like the
        load cell's (``match_filter_hz``), stepped by the box's ticks."""
        if self._match_k is None:
            return a
        beta = np.exp(self._match_k * ticks).tolist()
        y = self._af[name]
        out = []
        for b, x in zip(beta, a.tolist(), strict=True):
            y = x if y is None or b == 1.0 else b * y + (1.0 - b) * x
            out.append(y)
        self._af[name] = y
        return np.array(out)


__all__ = ["CompensationNode"]
