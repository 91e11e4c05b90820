"""The processing node: poses, wrenches, test states, reference → estimates, forces, peaks.

Two stages, each a plain class fed chunks of one stream at a time (one message live, thousands of
samples in replay) and returning what to publish (dora's node shape; tests feed lists in, get
lists out). The live services run them (``services/estimator.py``, ``services/compensator.py``);
:class:`ProcessingNode` chains both in one process for replay, ``simulate`` and the campaign. It
is the only implementation of the computation.

- :class:`EstimationNode`: both streams on the common timeline (:mod:`~.timeline`), the force
  calibrated and de-filtered (:mod:`~.loadcell`), the tare (:mod:`~.tare`), and every estimator
  fed the compliance-corrected position z + δ(F) (:mod:`~.compliance`) and the side inputs it
  takes (:mod:`~.sides`) → :class:`EstimateChunk` per estimator (``time_ns`` = the pose's τ).
- :class:`CompensationNode`: the same timeline, calibration and tare from the same messages (so
  the same numbers), delay-matched pairing of every force sample with each estimator's estimate
  for its time (:mod:`~.pairing`) → :class:`ForceChunk`; cycles on the poses and one Peak per
  compression and estimator (:mod:`~.peak_stage`).

Determinism: nothing here reads a clock, and every output depends on the samples' timestamps
only, never on how the streams are cut into chunks or interleaved — except where a wait runs out
(then flagged): a pose inside a tared test waits for the force at its time (a wrench at or after
it received by the pose's receive time + ``bound``, :mod:`~.pairing` has the same rule for the
estimates); if the other stream stalls altogether, an item is given up once its own stream is
``2·bound`` ahead. A test-state message arriving later than ``state_wait`` after the forces is
counted in ``late_states`` (the switch-over point then depends on arrival order).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from loadcomp.processing.accel import AccelChunk, AccelFront, accel_spec
from loadcomp.processing.arrays import Columns
from loadcomp.processing.front import ForceFront
from loadcomp.processing.loadcell import step_ticks
from loadcomp.processing.pairing import DelayMatcher, compensate, interp
from loadcomp.processing.peak_stage import CONFIG, LATE, LATE_ESTIMATE, UNTARED, PeakStage
from loadcomp.processing.settings import NodeSettings
from loadcomp.processing.sides import SideFeed, SideGroup
from loadcomp.processing.streams import EstimateChunk, ForceChunk, PoseChunk, WrenchChunk
from loadcomp.processing.tare import TareKeeper
from loadcomp.processing.timeline import FT_CLOCK_HZ, StreamTimeline
from loadcomp.proto import loadcomp_pb2 as pb

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]
Output = EstimateChunk | ForceChunk | pb.Peak

NEVER = -(1 << 62)
MAX_FORCE_HISTORY = 100_000
"""Force samples the estimation node keeps while no pose is waiting (no robot stream)."""


@dataclass
class NodeCounters:
    """What the node did; the services publish these on their diag topic."""

    poses: int = 0
    wrenches: int = 0
    estimates: int = 0
    forces: int = 0
    peaks: int = 0
    late_poses: int = 0
    side_out: int = 0
    """Poses decided while a side stream was out (:mod:`~.sides`): its estimators' late."""
    late_forces: int = 0
    late_states: int = 0


def _tare_keeper(st: NodeSettings) -> TareKeeper:
    return TareKeeper(st.tare, mode=st.tare_mode,
                      cycles=(st.peaks.hysteresis_mm, st.peaks.close_after_ns))


# =========================================================================== estimation
class EstimationNode:
    """Poses (+ wrenches, test state) → estimate chunks (module docstring)."""

    def __init__(self, st: NodeSettings, *, live: bool = True) -> None:
        self.st = st
        self.bank = st.bank(live=live)
        self.sides = SideFeed(self.bank)
        self.egm = StreamTimeline(st.egm_spec)
        self.force = ForceFront(st)
        self.accel = AccelFront(accel_spec(align=st.align_clocks, block_s=st.clock_block_s,
                                           window_blocks=st.clock_window_blocks), st.accel_axis)
        self.tare = _tare_keeper(st)
        self._w = Columns({"t": np.int64, "recv": np.int64, "f": np.float64})
        self._p = Columns({"seq": np.int64, "src": np.int64, "recv": np.int64, "tau": np.int64,
                           "z": np.float64})
        self._pc = Columns({"zc": np.float64, "late": np.bool_})  # of the first _corrected
        self._corrected = 0
        self._w_last = NEVER
        self._p_last = NEVER
        self._p_recv = NEVER
        self._p_first = NEVER  # the first pose's receive time
        self._tau_done = NEVER
        self._smooth: dict[str, list[Any]] = {n: [] for n in self.bank.names
                                              if not self.bank.causal(n)}
        self.counters = NodeCounters()

    @property
    def waiting(self) -> bool:
        """Poses are waiting for the force at their time (give the node each wrench now)."""
        return len(self._p) > self._corrected

    def on_wrenches(self, w: WrenchChunk) -> list[EstimateChunk]:
        if len(w) == 0:
            return []
        t, f, _ = self.force(w)
        self._w.append({"t": t, "recv": w.recv_time_ns, "f": f})
        self._w_last = int(t[-1])
        self.counters.wrenches += len(w)
        self.tare.add_forces(t, f)
        out = self._process()
        self._trim_forces()
        return out

    def on_poses(self, p: PoseChunk) -> list[EstimateChunk]:
        if len(p) == 0:
            return []
        tau = self.egm.map(p.seq, p.recv_time_ns)
        self._p_last = int(tau[-1])
        self._p_recv = max(self._p_recv, int(p.recv_time_ns[-1]))
        if self._p_first == NEVER:
            self._p_first = int(p.recv_time_ns[0])
        self.counters.poses += len(p)
        self.tare.add_poses(tau, p.z_mm)
        self._p.append({"seq": p.seq, "src": p.source_time_ns, "recv": p.recv_time_ns,
                        "tau": tau, "z": p.z_mm})
        return self._process()

    def on_side(self, name: str, t: IntArray, recv: IntArray, v: FloatArray
                ) -> list[EstimateChunk]:
        """Samples of a side stream other than the force (:mod:`~.sides`), on the timeline."""
        self.sides.add(name, t, recv, v)
        return self._process()

    def on_accel(self, c: AccelChunk) -> list[EstimateChunk]:
        """Tool accelerometer readings (:mod:`~.accel`) → the side stream ``accel``."""
        if len(c) == 0 or "accel" not in self.sides.streams:
            return []
        return self.on_side("accel", *self.accel(c))

    def on_test_state(self, s: pb.TestState) -> None:
        self.tare.on_running(s.recv_time_ns, s.running, max(self._w_last, self._p_last))
        self.counters.late_states = self.tare.late_states

    def on_box(self, m: pb.NetFtConfig) -> None:
        self.force.on_box(m)

    def finish(self) -> list[EstimateChunk]:
        """End of a recording: the non-causal smoothers' estimates (replay only)."""
        out = []
        for name, parts in self._smooth.items():
            if not parts:
                continue
            cols = {k: np.concatenate([c[k] for c in parts]) for k in parts[0]}
            est = self.bank.estimators[name]
            pp, vv, aa = est.batch(cols["tau"], cols["zc"])
            out.append(EstimateChunk(name, cols["seq"], cols["src"], cols["recv"], cols["tau"],
                                     cols["zc"], np.asarray(pp, float), np.asarray(vv, float),
                                     np.asarray(aa, float), cols["late"],
                                     self.bank.delays_s[name], False))
            parts.clear()
        self.counters.estimates += sum(len(c) for c in out)
        return out

    def _process(self) -> list[EstimateChunk]:
        """Decide the poses that can be: first the corrected position and the poses' own late
        flags (:meth:`_correct`, once per pose, when the first group may take it), then each
        estimator group as far as its side streams allow (:mod:`~.sides`)."""
        n = len(self._p)
        if n == 0:
            return []
        tau, recv = self._p.col("tau"), self._p.col("recv")
        needs = np.zeros(n, dtype=bool)  # the force at τ, for the compliance
        rest = np.zeros(n)
        if self.st.compliance is not None:
            ok, rest, _ = self.tare.columns(tau)
            needs = ok
            pending = self.tare.pending_from()
            wait_tare = tau >= pending if pending is not None else np.zeros(n, dtype=bool)
        else:
            wait_tare = np.zeros(n, dtype=bool)
        wt, wr = self._w.col("t"), self._w.col("recv")
        nw = len(wt)
        deadline = recv + self.st.bound_ns
        k = np.searchsorted(wt, tau, side="left")
        stalled = self._p_recv > deadline + self.st.bound_ns
        known = ((k < nw) | (int(wr[-1]) > deadline)) if nw else np.zeros(n, dtype=bool)
        wait_force = needs | self.sides.needs_force
        base = ~wait_tare & (~wait_force | known)
        base[:self._corrected] = True  # (their own part decided already)
        have, out_s = self.sides.known(tau, recv, self.st.bound_ns, self._p_first)
        ends = []
        for g in self.sides.groups:
            ok_g = base.copy()
            for name in g.streams:
                ok_g &= have[name] | out_s[name]
            undecided = np.flatnonzero(~(ok_g | stalled)[g.taken:])
            ends.append(g.taken + int(undecided[0]) if len(undecided) else n)
        if not ends:  # no causal estimator: the smoothers only
            undecided = np.flatnonzero(~(base | stalled))
            ends.append(int(undecided[0]) if len(undecided) else n)
        m = max(ends)
        if m > self._corrected:
            self._correct(slice(self._corrected, m), needs, rest, wait_tare, stalled, k)
            self._corrected = m
        out: list[EstimateChunk] = []
        for g, end in zip(self.sides.groups, ends, strict=False):
            if end <= g.taken:
                continue
            sl = slice(g.taken, end)
            side_late = np.zeros(end - g.taken, dtype=bool)  # a stream it takes not in time
            if g.streams:
                gone = np.zeros(end - g.taken, dtype=bool)
                for name in g.streams:
                    o = out_s[name][sl]
                    self.sides.note_out(name, o)
                    gone |= o
                    side_late |= (stalled[sl] & ~have[name][sl]) | o
                self.counters.side_out += int(gone.sum())
                self.counters.late_poses += int((side_late & ~gone
                                                 & ~self._pc.col("late")[sl]).sum())
            out.extend(self._estimate(g, sl, side_late, stalled[sl] & ~known[sl]))
            g.taken = end
        done = min((g.taken for g in self.sides.groups), default=m)
        self._tau_done = int(tau[done - 1]) if done else self._tau_done
        if done:
            self._p.drop_front(done)
            self._pc.drop_front(done)
            self._corrected -= done
            for g in self.sides.groups:
                g.taken -= done
        oldest = int(self._p.col("recv")[0]) if len(self._p) else int(recv[done - 1])
        self.sides.forget_before(oldest - 2 * self.st.bound_ns)
        return out

    def _correct(self, sl: slice, needs: NDArray[np.bool_], rest: FloatArray,
                 wait_tare: NDArray[np.bool_], stalled: NDArray[np.bool_], k: IntArray) -> None:
        """The compliance-corrected position z + δ(F) and the poses' own late flags (a tare or
        the force at τ not in time) of the poses ``sl``, kept beside them; the smoothers' copy."""
        tau, recv = self._p.col("tau")[sl], self._p.col("recv")[sl]
        wt, wr, wf = self._w.col("t"), self._w.col("recv"), self._w.col("f")
        nw = len(wt)
        deadline = recv + self.st.bound_ns
        zp = self._p.col("z")[sl].copy()
        need = needs[sl] & ~wait_tare[sl]
        late = wait_tare[sl] & stalled[sl]  # a tare never came in time: no correction
        if need.any() and nw:
            kc = np.minimum(k[sl], nw - 1)
            covered = (k[sl] < nw) & (wr[kc] <= deadline)
            f_at = interp(tau, wt, wf)
            if not covered.all():
                mi = np.searchsorted(wr, deadline, side="right") - 1
                f_at = np.where(covered, f_at, wf[np.maximum(mi, 0)])
            late |= need & ~covered
            assert self.st.compliance is not None
            delta = self.st.compliance.delta(np.maximum(f_at - rest[sl], 0.0))
            zc = np.where(need, zp + delta, zp)
        else:
            zc = zp
            late |= need  # no force at all
        self._pc.append({"zc": zc, "late": late})
        self.counters.late_poses += int(late.sum())
        if self._smooth:
            part = {"seq": self._p.col("seq")[sl].copy(), "src": self._p.col("src")[sl].copy(),
                    "recv": recv.copy(), "tau": tau.copy(), "zc": zc, "late": late}
            for parts in self._smooth.values():
                parts.append(part)

    def _estimate(self, g: SideGroup, sl: slice, side_late: NDArray[np.bool_],
                  force_late: NDArray[np.bool_]) -> list[EstimateChunk]:
        """Group ``g``'s estimates of the poses ``sl``: flagged late where the pose is, where
        the group's side streams were not there in time (``side_late``) and, for an estimator
        that takes the force, where that was not (``force_late``)."""
        seq, src = self._p.col("seq")[sl].copy(), self._p.col("src")[sl].copy()
        recv, tau = self._p.col("recv")[sl].copy(), self._p.col("tau")[sl].copy()
        zc = self._pc.col("zc")[sl].copy()
        late = self._pc.col("late")[sl] | side_late
        rows = self.sides.feed(g, tau, zc, self._w.col("t"), self._w.col("f"))
        m = len(zc)
        res = np.empty((len(g.names), m, 3))
        for i, row in enumerate(rows):
            for j, (_name, pp, vv, aa) in enumerate(row):
                res[j, i] = (pp, vv, aa)
        out = []
        for j, (name, est) in enumerate(zip(g.names, g.ests, strict=True)):
            lj = late | force_late if "force" in est.side_inputs else late
            out.append(EstimateChunk(name, seq, src, recv, tau, zc, res[j, :, 0].copy(),
                                     res[j, :, 1].copy(), res[j, :, 2].copy(), lj,
                                     self.bank.delays_s[name], True))
        self.counters.estimates += m * len(g.names)
        return out

    def _trim_forces(self) -> None:
        """Forget forces no pending or future pose can need (poses come in time order; a late
        pose takes the newest force received by its deadline, never an older one)."""
        wt, wr = self._w.col("t"), self._w.col("recv")
        if len(wt) < 4096:
            return
        if len(self._p):
            ref = int(self._p.col("tau")[0])
            dl = int(self._p.col("recv")[0]) + self.st.bound_ns
            j = min(int(np.searchsorted(wt, ref, side="left")),
                    int(np.searchsorted(wr, dl, side="right"))) - 2
            if self.sides.needs_force:  # keep the forces not yet given to the estimators
                j = min(j, int(np.searchsorted(wt, self.sides.force_given_t, side="right")))
        elif self._tau_done > NEVER:
            j = int(np.searchsorted(wt, self._tau_done, side="left")) - 2
        else:
            j = len(wt) - MAX_FORCE_HISTORY
        if j > 2048:
            self._w.drop_front(j)


# =========================================================================== compensation
class CompensationNode:
    """Wrenches + estimates (+ poses, test state, reference) → force chunks and Peaks."""

    def __init__(self, st: NodeSettings, *, live: bool = True) -> None:
        self.st = st
        bank = st.bank(live=live)
        self.names = bank.names
        self._causal = {n: bank.causal(n) for n in self.names}
        self.force = ForceFront(st)
        self.egm = StreamTimeline(st.egm_spec)
        self.tare = _tare_keeper(st)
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


# =========================================================================== both
class ProcessingNode:
    """Both stages in one process, as live but without sockets: replay, simulate, campaign.

    Each ``on_…`` returns the outputs in the order the live services would publish them.
    """

    def __init__(self, st: NodeSettings) -> None:
        self.st = st
        self.est = EstimationNode(st, live=False)
        self.comp = CompensationNode(st, live=False)

    def _then(self, ests: list[EstimateChunk], out: list[Output]) -> list[Output]:
        res: list[Output] = list(ests)
        res.extend(out)
        for e in ests:
            res.extend(self.comp.on_estimates(e))
        return res

    def on_poses(self, p: PoseChunk) -> list[Output]:
        ests = self.est.on_poses(p)
        return self._then(ests, self.comp.on_poses(p))

    def on_wrenches(self, w: WrenchChunk) -> list[Output]:
        ests = self.est.on_wrenches(w)
        return self._then(ests, self.comp.on_wrenches(w))

    def on_accel(self, c: AccelChunk) -> list[Output]:
        return self._then(self.est.on_accel(c), [])

    def on_test_state(self, s: pb.TestState) -> list[Output]:
        self.est.on_test_state(s)
        self.comp.on_test_state(s)
        return []

    def on_box(self, m: pb.NetFtConfig) -> list[Output]:
        self.est.on_box(m)
        self.comp.on_box(m)
        return []

    def on_reference(self, t: IntArray, f_n: FloatArray) -> list[Output]:
        return self.comp.on_reference(t, f_n)

    def finish(self) -> list[Output]:
        return self._then(self.est.finish(), [])

    @property
    def counters(self) -> NodeCounters:
        c = NodeCounters(**{k: getattr(self.comp.counters, k) for k in
                            ("poses", "wrenches", "forces", "peaks", "late_forces")})
        c.estimates = self.est.counters.estimates
        c.late_poses = self.est.counters.late_poses
        c.side_out = self.est.counters.side_out
        c.late_states = max(self.est.counters.late_states, self.comp.counters.late_states)
        return c


def outputs_by_kind(outs: Iterable[Output]) -> tuple[list[EstimateChunk], list[ForceChunk],
                                                       list[pb.Peak]]:
    """Split a node's outputs into estimates, forces and peaks (in order)."""
    e: list[EstimateChunk] = []
    f: list[ForceChunk] = []
    p: list[pb.Peak] = []
    for o in outs:
        if isinstance(o, EstimateChunk):
            e.append(o)
        elif isinstance(o, ForceChunk):
            f.append(o)
        else:
            p.append(o)
    return e, f, p


__all__ = ["CompensationNode", "EstimationNode", "ForceFront", "NodeCounters", "NodeSettings",
           "Output", "ProcessingNode", "outputs_by_kind"]
