"""The estimation stage of the node (:mod:`loadcomp.processing.node`): poses (+ wrenches, test
state, the tool accelerometer) → every estimator's estimates (``services/estimator.py``)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from loadcomp.processing.accel import AccelChunk, AccelFront, accel_spec
from loadcomp.processing.arrays import Columns
from loadcomp.processing.counters import NodeCounters
from loadcomp.processing.front import ForceFront
from loadcomp.processing.pairing import interp
from loadcomp.processing.settings import NodeSettings
from loadcomp.processing.sides import SideFeed, SideGroup
from loadcomp.processing.streams import EstimateChunk, PoseChunk, WrenchChunk
from loadcomp.processing.timeline import StreamTimeline
from loadcomp.proto import loadcomp_pb2 as pb

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]

NEVER = -(1 << 62)
MAX_FORCE_HISTORY = 100_000
"""Force samples the estimation node keeps while no pose is waiting (no robot stream)."""


class EstimationNode:
    """Poses (+ wrenches, test state) → estimate chunks (:mod:`loadcomp.processing.node`)."""

    def __init__(self, st: NodeSettings, *, live: bool = True) -> None:
        self.st = st
        self.bank = st.bank(live=live)
        self.sides = SideFeed(self.bank)
        self.egm = StreamTimeline(st.egm_spec)
        self.force = ForceFront(st)
        self.accel = AccelFront(accel_spec(align=st.align_clocks, block_s=st.clock_block_s,
                                           window_blocks=st.clock_window_blocks), st.accel_axis)
        self.tare = st.tare_keeper()
        self._w = Columns({"t": np.int64, "recv": np.int64, "f": np.float64})
        self._p = Columns({"seq": np.int64, "src": np.int64, "recv": np.int64, "tau": np.int64,
                           "z": np.float64})
        # the corrected position and own late flag of _p's first _corrected poses (_correct)
        self._pc = Columns({"zc": np.float64, "late": np.bool_})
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
        self.add_wrenches(w)
        return self._process()

    def add_wrenches(self, w: WrenchChunk) -> None:
        """Take force samples without deciding anything: the next call decides them with its
        own input, at once (the live service's held wrenches before the pose that needs them;
        outputs depend on timestamps only, so this changes no number)."""
        if len(w) == 0:
            return
        t, f, _ = self.force(w)
        self._w.append({"t": t, "recv": w.recv_time_ns, "f": f})
        self._w_last = int(t[-1])
        self.counters.wrenches += len(w)
        self.tare.add_forces(t, f)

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
        """Decide what can be (:meth:`_decide`), then forget the forces no pose can need."""
        out = self._decide()
        self._trim_forces()
        return out

    def _decide(self) -> list[EstimateChunk]:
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


__all__ = ["EstimationNode"]
