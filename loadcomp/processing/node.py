"""The processing node: poses, wrenches, test states, reference → estimates, forces, peaks.

Two stages, each a plain class fed chunks of one stream at a time (one message live, thousands of
samples in replay) and returning what to publish (dora's node shape; tests feed lists in, get
lists out). The live services run them (``services/estimator.py``, ``services/compensator.py``);
:class:`ProcessingNode` chains both in one process for replay, ``simulate`` and the campaign. It
is the only implementation of the computation.

- :class:`EstimationNode` (:mod:`~.estimation_node`): both streams on the common timeline
  (:mod:`~.timeline`), the force calibrated and de-filtered (:mod:`~.loadcell`), the tare
  (:mod:`~.tare`), and every estimator fed the compliance-corrected position z + δ(F)
  (:mod:`~.compliance`) and the side inputs it takes (:mod:`~.sides`; the estimators in groups by
  the side streams they take) → :class:`EstimateChunk` per estimator (``time_ns`` = the pose's τ).
- :class:`CompensationNode` (:mod:`~.compensation_node`): the same timeline, calibration and tare
  from the same messages (so the same numbers), delay-matched pairing of every force sample with
  each estimator's estimate for its time (:mod:`~.pairing`) → :class:`ForceChunk`; cycles on the
  poses and one Peak per compression and estimator (:mod:`~.peak_stage`).

Determinism: nothing here reads a clock, and every output depends on the samples' timestamps
only, never on how the streams are cut into chunks or interleaved — except where a wait runs out
(then flagged): a pose inside a tared test waits for the force at its time (a wrench at or after
it received by the pose's receive time + ``bound``, :mod:`~.pairing` has the same rule for the
estimates); if the other stream stalls altogether, an item is given up once its own stream is
``2·bound`` ahead. A test-state message arriving later than ``state_wait`` after the forces is
counted in ``late_states`` (the switch-over point then depends on arrival order).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from numpy.typing import NDArray

from loadcomp.processing.accel import AccelChunk
from loadcomp.processing.compensation_node import CompensationNode
from loadcomp.processing.counters import NodeCounters
from loadcomp.processing.estimation_node import EstimationNode
from loadcomp.processing.front import ForceFront
from loadcomp.processing.settings import NodeSettings
from loadcomp.processing.streams import EstimateChunk, ForceChunk, Output, PoseChunk, WrenchChunk
from loadcomp.proto import loadcomp_pb2 as pb

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]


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
