"""The services' receive callback (:meth:`loadcomp.processing.live._LiveNode.receiver`), no bus."""

from __future__ import annotations

from typing import Any

from loadcomp.processing.live import LiveCompensator, LiveEstimator
from loadcomp.processing.settings import NodeSettings
from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.runtime.bus import Received
from loadcomp.runtime.diag import DiagCounters


def _received(topic: str, payload: bytes) -> Received:
    return Received(f"cell1/{topic}", payload, "protobuf/loadcomp.x")


def test_a_bad_payload_is_counted_with_its_error_and_an_unknown_topic_is_rejected() -> None:
    for live in (LiveEstimator(NodeSettings()), LiveCompensator(NodeSettings())):
        d = DiagCounters()
        published: list[list[Any]] = []
        handle = live.receiver(published.append, d)
        handle(_received("robot/pose", b"\xff\xff\xff"))  # not a protobuf message
        assert (d.received, d.malformed, d.rejected) == (1, 1, 0)
        assert d.last_error.startswith("cell1/robot/pose: ")
        handle(_received("no/such/topic", b""))
        assert (d.received, d.malformed, d.rejected) == (2, 1, 1)
        assert published == []
        pose = pb.Pose(seq=1, source_time_ns=1_000_000, recv_time_ns=2_000_000, z_mm=-1.0)
        handle(_received("robot/pose", pose.SerializeToString()))
        assert (d.received, d.malformed, d.rejected) == (3, 1, 1)
        assert len(published) == 1  # what the stage returned, handed over as it is
