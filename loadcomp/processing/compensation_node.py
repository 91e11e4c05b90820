"""The compensation stage of the node (:mod:`loadcomp.processing.node`): wrenches + estimates
(+ poses, test state, reference) → compensated forces and peaks (``services/compensator.py``)."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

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
        self._fresh = False  # force samples taken that no release over every estimator saw
        self._match_k = (None if st.match_filter_hz is None
                         else -2.0 * math.pi * st.match_filter_hz / FT_CLOCK_HZ)
        self._af: dict[str, float | None] = dict.fromkeys(self.names)
        self.peaks = PeakStage(st.peaks, st.compliance, self._causal, st.free_air_reference)
        self.counters = NodeCounters()

    # -- inputs ----------------------------------------------------------------------------
    def on_wrenches(self, w: WrenchChunk) -> list[Output]:
        self.add_wrenches(w)
        return self._release_all() if self._fresh else []

    def add_wrenches(self, w: WrenchChunk) -> None:
        """Put force samples through the front into the pending table without releasing any:
        the next call releases them with its own input, at once (the live service's held
        wrenches before the estimates that need them; outputs depend on timestamps only)."""
        if len(w) == 0:
            return
        t, f, flags = self.force(w)
        self._w_last = int(t[-1])
        self._w_recv = max(self._w_recv, int(w.recv_time_ns[-1]))
        self.counters.wrenches += len(w)
        self.tare.add_forces(t, f)
        self._f.append({"seq": w.seq, "src": w.source_time_ns, "recv": w.recv_time_ns, "t": t,
                        "f": f, "flags": flags, "ticks": step_ticks(w.ft_sequence, self._ft_prev)})
        self._ft_prev = int(w.ft_sequence[-1])
        self._fresh = True

    def on_estimates(self, *chunks: EstimateChunk) -> list[Output]:
        """Estimates of one or several estimators (one chunk each, as one message carries them):
        all taken, then the forces they decide released — the same outputs as one call per
        chunk, with the release's fixed cost paid once."""
        names = []
        for e in chunks:
            m = self.matchers.get(e.estimator)
            if m is None or len(e) == 0:
                continue
            m.add_estimates(e.time_ns, e.a_mm_s2, e.recv_time_ns, e.late)
            names.append(e.estimator)
        if self._fresh:  # force samples taken since the last release: any estimator may
            return self._release_all()  # decide some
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
            out.extend(self._release_all())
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
    def _release_all(self) -> list[Output]:
        self._fresh = False
        return self._release(self.names)

    def _release(self, names: Iterable[str]) -> list[Output]:
        out: list[Output] = []
        names = list(names)
        lo = min((self._cursor[n] for n in names), default=self._f.end)
        t = self._f.col("t")[lo - self._f.base:]
        pending = self.tare.pending_from()  # samples from then on wait for that tare
        hi = lo + (len(t) if pending is None
                   else int(np.searchsorted(t, pending, side="left")))
        tared: _Tared | None = None
        for name in names:
            if not self._can_decide(name, hi):
                continue
            if tared is None:  # the tare's columns, once for every estimator of this release
                tared = self._tared(lo, hi)
            rel = self._release_one(name, hi, tared)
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

    def _can_decide(self, name: str, hi: int) -> bool:
        """Whether estimator ``name`` can decide its first pending sample below stream index
        ``hi`` (most calls: new wrenches, no estimate for them yet)."""
        i = self._cursor[name]
        if i >= hi:
            return False
        j = i - self._f.base
        return self.matchers[name].can_decide(int(self._f.col("t")[j]),
                                              int(self._f.col("recv")[j]), self._w_recv)

    def _tared(self, lo: int, hi: int) -> _Tared:
        """The tared force of the pending samples numbered [lo, hi)."""
        sl = slice(lo - self._f.base, hi - self._f.base)
        ok, rest, mass = self.tare.columns(self._f.col("t")[sl])
        f_cal = self._f.col("f")[sl]
        flags_in = self._f.col("flags")[sl]
        ok &= (flags_in & CONFIG) == 0  # refused: the box differs from the configuration
        return _Tared(lo, ok, np.where(ok, f_cal - rest, f_cal), np.where(ok, mass, 0.0),
                      (flags_in | np.where(ok, 0, UNTARED)).astype(np.int64, copy=False))

    def _release_one(self, name: str, hi: int, tared: _Tared
                     ) -> tuple[ForceChunk, IntArray] | None:
        """Estimator ``name``'s newly decided force samples (below stream index ``hi``) and
        their peak-stage flags."""
        a0 = self._cursor[name] - self._f.base
        b0 = hi - self._f.base
        m, a, late, used_late = self.matchers[name].decide(
            self._f.col("t")[a0:b0], self._f.col("recv")[a0:b0], self._w_recv)
        if m == 0:
            return None
        sl = slice(a0, a0 + m)
        k = slice(self._cursor[name] - tared.lo, self._cursor[name] - tared.lo + m)
        self._cursor[name] += m
        a = self._matched(name, a, self._f.col("ticks")[sl])
        ok, f_mes, mass = tared.ok[k], tared.f_mes[k], tared.mass[k]
        comp = np.where(ok, compensate(f_mes, a, mass), f_mes)
        flags = (tared.flags[k] | np.where(late, LATE, 0)
                 | np.where(used_late, LATE_ESTIMATE, 0)).astype(np.int64)
        self.counters.forces += m
        c = self._f
        return ForceChunk(name, c.col("seq")[sl].copy(), c.col("src")[sl].copy(),
                          c.col("recv")[sl].copy(), c.col("t")[sl].copy(),
                          c.col("f")[sl].copy(), f_mes, comp, a, mass, ok,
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


@dataclass(frozen=True, slots=True)
class _Tared:
    """The tared force of pending samples numbered from ``lo``, the same for every estimator
    (fresh arrays of one release; the chunks it releases hold views of them): whether a valid
    tare is in force (and the box matches the configuration), F_mes = F_cal − F_rest (N; F_cal
    where not tared), m_tool (kg; 0 where not tared), the flags so far."""

    lo: int
    ok: NDArray[np.bool_]
    f_mes: FloatArray
    mass: FloatArray
    flags: IntArray


__all__ = ["CompensationNode"]
