"""The estimator's and the compensator's service logic without sockets: messages in, outputs out.

Each live service hands its Zenoh samples (topic relative to the cell, payload) to one of these and
publishes what comes back; tests and the pipeline benchmark drive them the same way without a bus.
Wrenches come in pose-aligned batches (``ft/wrenches``; single ``ft/wrench`` records, as ``loadcomp
play`` sends them, work too) and are held until the node needs them
(:class:`~.streams.WrenchBuffer`): the estimator needs them when a pose arrives or waits for the
force at its time, the compensator when an estimate arrives; :meth:`_LiveNode.tick` (every 0.1 s)
hands over the rest, so the tare and the stall rule never wait longer. Outputs depend on
timestamps only, so holding changes no number. :meth:`_LiveNode.receiver` is the services' one
receive callback: it counts what came, what was refused and why, and never raises into the bus.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Generic, Protocol, TypeVar

import numpy as np

from loadcomp.processing.accel import AccelChunk
from loadcomp.processing.node import CompensationNode, EstimationNode, Output
from loadcomp.processing.settings import NodeSettings
from loadcomp.processing.streams import EstimateChunk, PoseChunk, WrenchBuffer, WrenchChunk
from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.runtime.bus import Received
from loadcomp.runtime.diag import DiagCounters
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
    relative,
)

Out = TypeVar("Out", EstimateChunk, Output)


class UnknownTopic(ValueError):
    """A message on a topic the service does not consume."""


class _Stage(Protocol[Out]):
    """What :class:`_LiveNode` calls on its node (either stage of :mod:`~.node`)."""

    def on_wrenches(self, w: WrenchChunk) -> list[Out]: ...
    def add_wrenches(self, w: WrenchChunk) -> None: ...
    def on_test_state(self, s: pb.TestState) -> None: ...
    def on_box(self, m: pb.NetFtConfig) -> None: ...


class _LiveNode(ABC, Generic[Out]):
    """What both services share: the held wrenches, the test-state and box messages, and the
    receive callback (:meth:`receiver`)."""

    node: _Stage[Out]

    def __init__(self) -> None:
        self._held = WrenchBuffer()

    @abstractmethod
    def on_message(self, topic: str, payload: bytes) -> list[Out]:
        """One sample (``topic`` relative to the cell); raises on a bad payload or topic."""

    def receiver(self, publish: Callable[[list[Out]], None], d: DiagCounters
                 ) -> Callable[[Received], None]:
        """The service's callback for one received sample (run in Zenoh's receive thread):
        counted in ``d`` as received, then ``rejected`` (a topic this stage does not consume) or
        ``malformed`` (a payload it cannot take, the error kept as ``last_error``) — never
        raising into the bus — else its outputs handed to ``publish``."""

        def handle(r: Received) -> None:
            d.received += 1
            try:
                out = self.on_message(relative(r.key), r.payload)
            except UnknownTopic:
                d.rejected += 1
                return
            except Exception as err:  # noqa: BLE001 - count, never crash
                d.malformed += 1
                d.error(f"{r.key}: {err}")
                return
            publish(out)

        return handle

    def _wrenches(self) -> list[Out]:
        chunk = self._held.take()
        return self.node.on_wrenches(chunk) if chunk is not None else []

    def _hand_over(self) -> None:
        """Give the node the held wrenches without a decision: the message that needs them
        (a pose, estimates) then decides both at once."""
        chunk = self._held.take()
        if chunk is not None:
            self.node.add_wrenches(chunk)

    def _hold(self, topic: str, payload: bytes) -> bool | None:
        """Hold a wrench message: True when the buffer is full; None when ``topic`` is not one."""
        if topic == WRENCHES:
            return self._held.extend(pb.WrenchBatch.FromString(payload).wrenches)
        if topic == WRENCH:  # one record per sample: `loadcomp play` of a recording
            return self._held.add(pb.Wrench.FromString(payload))
        return None

    def _state(self, topic: str, payload: bytes) -> list[Out] | None:
        """A test state or the box's configuration (the held wrenches first, they come before
        it); None when ``topic`` is neither."""
        if topic == TEST_STATE:
            out = self._wrenches()
            self.node.on_test_state(pb.TestState.FromString(payload))
            return out
        if topic == NETFT_CONFIG:
            out = self._wrenches()
            self.node.on_box(pb.NetFtConfig.FromString(payload))
            return out
        return None

    def tick(self) -> list[Out]:
        """Hand over the wrenches held (the service calls this every 0.1 s)."""
        return self._wrenches()


class LiveEstimator(_LiveNode[EstimateChunk]):
    """Poses, wrenches, test states (and the tool accelerometer, when an estimator takes it)
    → estimates (``services/estimator.py``)."""

    node: EstimationNode

    def __init__(self, st: NodeSettings) -> None:
        super().__init__()
        self.node = EstimationNode(st, live=True)
        self.topics: tuple[str, ...] = (POSE, WRENCHES, WRENCH, TEST_STATE, NETFT_CONFIG)
        if "accel" in self.node.sides.streams:
            self.topics += (REF_ACCEL,)

    def on_message(self, topic: str, payload: bytes) -> list[EstimateChunk]:
        """One sample (``topic`` relative to the cell); raises on a bad payload or topic."""
        full = self._hold(topic, payload)
        if full is not None:
            return self._wrenches() if full or self.node.waiting else []
        if topic == POSE:
            p = PoseChunk.from_messages([pb.Pose.FromString(payload)])
            self._hand_over()
            return self.node.on_poses(p)
        if topic == REF_ACCEL and REF_ACCEL in self.topics:
            c = AccelChunk.of([pb.RefAccel.FromString(payload)])
            self._hand_over()
            return self.node.on_accel(c)
        state = self._state(topic, payload)
        if state is None:
            raise UnknownTopic(topic)
        return state


class LiveCompensator(_LiveNode[Output]):
    """Wrenches, estimates, poses, test states, truth → forces and peaks
    (``services/compensator.py``)."""

    topics = (WRENCHES, WRENCH, ESTIMATES, f"{ESTIMATE}/*", POSE, TEST_STATE, TRUTH,
              NETFT_CONFIG)

    node: CompensationNode

    def __init__(self, st: NodeSettings) -> None:
        super().__init__()
        self.node = CompensationNode(st, live=True)

    def _estimates(self, ms: list[pb.Estimate]) -> list[Output]:
        """This compensator's estimates among ``ms`` (not another compensator's estimators),
        with the held wrenches: each estimator's as one chunk, all released together."""
        by_estimator: dict[str, list[pb.Estimate]] = {}
        for m in ms:
            if m.estimator in self.node.matchers:
                by_estimator.setdefault(m.estimator, []).append(m)
        if not by_estimator:
            return []
        chunks = [EstimateChunk.from_messages(mine) for mine in by_estimator.values()]
        self._hand_over()
        return self.node.on_estimates(*chunks)

    def on_message(self, topic: str, payload: bytes) -> list[Output]:
        """One sample (``topic`` relative to the cell); raises on a bad payload or topic."""
        full = self._hold(topic, payload)
        if full is not None:
            return self._wrenches() if full else []
        if topic == ESTIMATES:
            return self._estimates(list(pb.EstimateBatch.FromString(payload).estimates))
        if topic.startswith(ESTIMATE + "/"):  # one estimate per sample: `loadcomp play`
            return self._estimates([pb.Estimate.FromString(payload)])
        if topic == POSE:
            return self.node.on_poses(PoseChunk.from_messages([pb.Pose.FromString(payload)]))
        if topic == TRUTH:
            m = pb.Truth.FromString(payload)
            return self.node.on_reference(np.array([m.recv_time_ns], dtype=np.int64),
                                          np.array([m.contact_force_n]))
        state = self._state(topic, payload)
        if state is None:
            raise UnknownTopic(topic)
        return state


__all__ = ["LiveCompensator", "LiveEstimator", "UnknownTopic"]
