"""The estimator's and the compensator's service logic without sockets: messages in, outputs out.

Each live service hands its Zenoh samples (topic relative to the cell, payload) to one of these and
publishes what comes back; tests and the pipeline benchmark drive them the same way without a bus.
Wrenches come in pose-aligned batches (``ft/wrenches``; single ``ft/wrench`` records, as ``loadcomp
play`` sends them, work too) and are held until the node needs them
(:class:`~.streams.WrenchBuffer`): the estimator needs them when a pose arrives or waits for the
force at its time, the compensator when an estimate arrives; :meth:`tick` (every 0.1 s) hands over
the rest, so the tare and the stall rule never wait longer. Outputs depend on timestamps only, so
holding changes no number.
"""

from __future__ import annotations

import numpy as np

from loadcomp.processing.accel import AccelChunk
from loadcomp.processing.node import CompensationNode, EstimationNode, Output
from loadcomp.processing.settings import NodeSettings
from loadcomp.processing.streams import EstimateChunk, PoseChunk, WrenchBuffer
from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.runtime.topics import (
    ESTIMATE,
    ESTIMATES,
    NETFT_CONFIG,
    POSE,
    REF_ACCEL,
    TEST_STATE,
    TRUTH,
    WRENCH,
    WRENCHES,
)


class UnknownTopic(ValueError):
    """A message on a topic the service does not consume."""


class LiveEstimator:
    """Poses, wrenches, test states (and the tool accelerometer, when an estimator takes it)
    → estimates (``services/estimator.py``)."""

    def __init__(self, st: NodeSettings) -> None:
        self.node = EstimationNode(st, live=True)
        self._held = WrenchBuffer()
        self.topics: tuple[str, ...] = (POSE, WRENCHES, WRENCH, TEST_STATE, NETFT_CONFIG)
        if "accel" in self.node.sides.streams:
            self.topics += (REF_ACCEL,)

    def _wrenches(self) -> list[EstimateChunk]:
        chunk = self._held.take()
        return self.node.on_wrenches(chunk) if chunk is not None else []

    def on_message(self, topic: str, payload: bytes) -> list[EstimateChunk]:
        """One sample (``topic`` relative to the cell); raises on a bad payload or topic."""
        if topic == WRENCHES:
            full = self._held.extend(pb.WrenchBatch.FromString(payload).wrenches)
            return self._wrenches() if full or self.node.waiting else []
        if topic == WRENCH:  # one record per sample: `loadcomp play` of a recording
            full = self._held.add(pb.Wrench.FromString(payload))
            return self._wrenches() if full or self.node.waiting else []
        if topic == POSE:
            out = self._wrenches()
            return out + self.node.on_poses(PoseChunk.from_messages([pb.Pose.FromString(payload)]))
        if topic == TEST_STATE:
            out = self._wrenches()
            self.node.on_test_state(pb.TestState.FromString(payload))
            return out
        if topic == NETFT_CONFIG:
            out = self._wrenches()
            self.node.on_box(pb.NetFtConfig.FromString(payload))
            return out
        if topic == REF_ACCEL and REF_ACCEL in self.topics:
            out = self._wrenches()
            return out + self.node.on_accel(AccelChunk.of([pb.RefAccel.FromString(payload)]))
        raise UnknownTopic(topic)

    def tick(self) -> list[EstimateChunk]:
        return self._wrenches()


class LiveCompensator:
    """Wrenches, estimates, poses, test states, truth → forces and peaks
    (``services/compensator.py``)."""

    topics = (WRENCHES, WRENCH, ESTIMATES, f"{ESTIMATE}/*", POSE, TEST_STATE, TRUTH,
              NETFT_CONFIG)

    def __init__(self, st: NodeSettings) -> None:
        self.node = CompensationNode(st, live=True)
        self._held = WrenchBuffer()

    def _wrenches(self) -> list[Output]:
        chunk = self._held.take()
        return self.node.on_wrenches(chunk) if chunk is not None else []

    def on_message(self, topic: str, payload: bytes) -> list[Output]:
        """One sample (``topic`` relative to the cell); raises on a bad payload or topic."""
        if topic == WRENCHES:
            full = self._held.extend(pb.WrenchBatch.FromString(payload).wrenches)
            return self._wrenches() if full else []
        if topic == WRENCH:
            return self._wrenches() if self._held.add(pb.Wrench.FromString(payload)) else []
        if topic == ESTIMATES:
            by_estimator: dict[str, list[pb.Estimate]] = {}
            for m in pb.EstimateBatch.FromString(payload).estimates:
                if m.estimator in self.node.matchers:  # not another compensator's estimator
                    by_estimator.setdefault(m.estimator, []).append(m)
            out = self._wrenches() if by_estimator else []
            for ms in by_estimator.values():
                out += self.node.on_estimates(EstimateChunk.from_messages(ms))
            return out
        if topic.startswith(ESTIMATE + "/"):  # one estimate per sample: `loadcomp play`
            m = pb.Estimate.FromString(payload)
            if m.estimator not in self.node.matchers:
                return []  # another compensator's estimator
            return self._wrenches() + self.node.on_estimates(EstimateChunk.from_messages([m]))
        if topic == POSE:
            return self.node.on_poses(PoseChunk.from_messages([pb.Pose.FromString(payload)]))
        if topic == TEST_STATE:
            out = self._wrenches()
            self.node.on_test_state(pb.TestState.FromString(payload))
            return out
        if topic == NETFT_CONFIG:
            out = self._wrenches()
            self.node.on_box(pb.NetFtConfig.FromString(payload))
            return out
        if topic == TRUTH:
            m = pb.Truth.FromString(payload)
            return self.node.on_reference(np.array([m.recv_time_ns], dtype=np.int64),
                                          np.array([m.contact_force_n]))
        raise UnknownTopic(topic)

    def tick(self) -> list[Output]:
        return self._wrenches()


__all__ = ["LiveCompensator", "LiveEstimator", "UnknownTopic"]
