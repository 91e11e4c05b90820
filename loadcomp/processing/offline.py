"""The node over whole recorded streams: cut into windows of log time, fed in a fixed order.

Replay, ``simulate`` and the campaign feed the same
:class:`~loadcomp.processing.node.ProcessingNode` the live services run. The streams (in log order,
i.e. by host receive time) are cut into windows of ``window_ns`` of receive time; each window's
test states, reference samples, accelerometer readings, wrenches and poses are fed in that order
(the Net F/T's announcements right after the test states). Since the node's outputs depend on
timestamps only (its docstring), the window length changes nothing as long as it stays below the
wait bound (the stall rules compare receive times across 2·bound): :func:`window_ns` picks half
the bound, at most 0.5 s.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from loadcomp.processing.accel import AccelChunk
from loadcomp.processing.node import NodeCounters, Output, ProcessingNode
from loadcomp.processing.settings import NodeSettings
from loadcomp.processing.streams import (
    EstimateChunk,
    ForceChunk,
    PoseChunk,
    WrenchChunk,
    concat,
    slice_rows,
)
from loadcomp.processing.tare import TareResult
from loadcomp.processing.timeline import StreamTimeline
from loadcomp.proto import loadcomp_pb2 as pb

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]

MAX_WINDOW_NS = 500_000_000


def window_ns(st: NodeSettings) -> int:
    """Replay window: half the wait bound, at most 0.5 s (module docstring)."""
    return max(1_000_000, min(st.bound_ns // 2, MAX_WINDOW_NS))


@dataclass(frozen=True)
class Reference:
    """Reference force samples (the simulator's truth), host ns and N, in log order."""

    t_ns: IntArray
    force_n: FloatArray

    def __len__(self) -> int:
        return len(self.t_ns)


@dataclass(frozen=True)
class InputWindow:
    """One window of the node's inputs (any part may be empty); ``end_ns``: every sample in it
    was received before this (0: not known)."""

    states: list[pb.TestState]
    reference: Reference | None
    wrench: WrenchChunk | None
    pose: PoseChunk | None
    end_ns: int = 0
    boxes: list[pb.NetFtConfig] = field(default_factory=list)
    accel: AccelChunk | None = None


@dataclass(frozen=True)
class NodeInputs:
    """A session's raw streams, each in log order."""

    pose: PoseChunk
    wrench: WrenchChunk
    states: list[pb.TestState]
    reference: Reference | None = None
    boxes: list[pb.NetFtConfig] = field(default_factory=list)
    accel: AccelChunk | None = None  # the tool accelerometer's readings (when recorded)

    @property
    def has_accel(self) -> bool:
        """Whether the session recorded any tool-accelerometer reading."""
        return self.accel is not None and len(self.accel) > 0

    @classmethod
    def joined(cls, windows: Iterable[InputWindow]) -> NodeInputs:
        """Consecutive windows (in log order) as one session's inputs: each stream's parts
        joined in order (the inverse of :meth:`windows`)."""
        ws = list(windows)
        refs = [w.reference for w in ws if w.reference is not None]
        accel = [w.accel for w in ws if w.accel is not None]
        return cls(concat(PoseChunk, [w.pose for w in ws if w.pose is not None]),
                   concat(WrenchChunk, [w.wrench for w in ws if w.wrench is not None]),
                   [s for w in ws for s in w.states],
                   Reference(np.concatenate([r.t_ns for r in refs]),
                             np.concatenate([r.force_n for r in refs])) if refs else None,
                   [b for w in ws for b in w.boxes],
                   concat(AccelChunk, accel) if accel else None)

    def windows(self, width_ns: int) -> Iterator[InputWindow]:
        """The inputs cut into windows of receive time (module docstring)."""
        pr, wr = self.pose.recv_time_ns, self.wrench.recv_time_ns
        sr = np.array([s.recv_time_ns for s in self.states], dtype=np.int64)
        br = np.array([b.recv_time_ns for b in self.boxes], dtype=np.int64)
        rr = self.reference.t_ns if self.reference is not None else np.zeros(0, np.int64)
        ar = self.accel.recv_time_ns if self.accel is not None else np.zeros(0, np.int64)
        firsts = [int(a[0]) for a in (pr, wr, sr, rr, ar) if len(a)]
        lasts = [int(a[-1]) for a in (pr, wr, sr, rr, ar) if len(a)]
        if not firsts:
            return
        t = min(firsts)
        end = max(lasts)
        pos = {"p": 0, "w": 0, "s": 0, "r": 0, "b": 0, "a": 0}
        while t <= end:
            hi = t + width_ns
            cut = {k: int(np.searchsorted(a, hi, side="left"))
                   for k, a in (("p", pr), ("w", wr), ("s", sr), ("r", rr), ("b", br),
                                ("a", ar))}
            ref = None
            if self.reference is not None and cut["r"] > pos["r"]:
                sl = slice(pos["r"], cut["r"])
                ref = Reference(self.reference.t_ns[sl], self.reference.force_n[sl])
            wch = slice_rows(self.wrench, pos["w"], cut["w"]) if cut["w"] > pos["w"] else None
            pch = slice_rows(self.pose, pos["p"], cut["p"]) if cut["p"] > pos["p"] else None
            ach = (self.accel.rows(pos["a"], cut["a"])
                   if self.accel is not None and cut["a"] > pos["a"] else None)
            yield InputWindow(self.states[pos["s"]:cut["s"]], ref, wch, pch, hi,
                              self.boxes[pos["b"]:cut["b"]], ach)
            pos = cut
            t = hi


def feed(node: ProcessingNode, w: InputWindow) -> list[Output]:
    """One window into the node, in the fixed order (module docstring)."""
    out: list[Output] = []
    for s in w.states:
        out.extend(node.on_test_state(s))
    for b in w.boxes:
        out.extend(node.on_box(b))
    if w.reference is not None:
        out.extend(node.on_reference(w.reference.t_ns, w.reference.force_n))
    if w.accel is not None:
        out.extend(node.on_accel(w.accel))
    if w.wrench is not None:
        out.extend(node.on_wrenches(w.wrench))
    if w.pose is not None:
        out.extend(node.on_poses(w.pose))
    return out


def run_windows(node: ProcessingNode, windows: Iterable[InputWindow]) -> Iterator[list[Output]]:
    """Every window's outputs, then (a last list) the non-causal smoothers' at the end."""
    for w in windows:
        yield feed(node, w)
    yield node.finish()


@dataclass
class NodeResult:
    """Everything the node produced over a session, per estimator, plus what it learned."""

    settings: NodeSettings
    estimates: dict[str, EstimateChunk]
    forces: dict[str, ForceChunk]
    peaks: dict[str, list[pb.Peak]]
    tares: list[TareResult]
    pose_time_ns: IntArray
    counters: NodeCounters
    late_forces: dict[str, int] = field(default_factory=dict)


def collect(st: NodeSettings, node: ProcessingNode, outputs: Iterable[list[Output]],
            pose: PoseChunk) -> NodeResult:
    """Concatenate a run's outputs per estimator."""
    est: dict[str, list[EstimateChunk]] = {e.label: [] for e in st.estimators}
    frc: dict[str, list[ForceChunk]] = {e.label: [] for e in st.estimators}
    pks: dict[str, list[pb.Peak]] = {e.label: [] for e in st.estimators}
    for outs in outputs:
        for o in outs:
            if isinstance(o, EstimateChunk):
                est[o.estimator].append(o)
            elif isinstance(o, ForceChunk):
                frc[o.estimator].append(o)
            else:
                pks[o.estimator].append(o)
    tau = StreamTimeline(st.egm_spec).map(pose.seq, pose.recv_time_ns)
    bank = st.bank(live=False)
    return NodeResult(st, {k: concat(EstimateChunk, v, estimator=k, delay_s=bank.delays_s[k],
                                     causal=bank.causal(k)) for k, v in est.items()},
                      {k: concat(ForceChunk, v, estimator=k) for k, v in frc.items()}, pks,
                      list(node.comp.tare.results), tau, node.counters,
                      {n: m.late for n, m in node.comp.matchers.items()})


def run_node(inputs: NodeInputs, st: NodeSettings) -> NodeResult:
    """The node over a whole session (module docstring)."""
    node = ProcessingNode(st)
    outs = run_windows(node, inputs.windows(window_ns(st)))
    return collect(st, node, outs, inputs.pose)


__all__ = ["InputWindow", "NodeInputs", "NodeResult", "Reference", "collect", "feed",
           "run_node", "run_windows", "window_ns"]

