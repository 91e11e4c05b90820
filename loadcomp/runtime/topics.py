"""The key-expression / MCAP-topic contract: which message type lives on which topic.

Topics are ``<cell>/<path>``; Zenoh key expressions and MCAP topics are the same strings.
"""

from __future__ import annotations

from foxglove_schemas_protobuf.Log_pb2 import Log as FoxgloveLog
from google.protobuf.message import Message

from loadcomp.proto import loadcomp_pb2 as pb

POSE = "robot/pose"
WRENCH = "ft/wrench"
TEST_STATE = "test/state"
TRUTH = "sim/truth"
SIM_EPOCH = "sim/epoch"
REF_DEPTH = "ref/depth"  # the lab's interferometer on the tool
REF_ACCEL = "ref/accel"  # the lab's accelerometer on the tool
ESTIMATE = "estimate"  # estimate/<estimator>
FORCE = "force"  # force/<estimator>
PEAK = "peak"  # peak/<estimator>
DIAG = "diag"  # diag/<service>
LOG = "log"  # log/<service>: the service's Python log records as foxglove.Log
STREAM = "stream"  # stream/<egm|rdt>: an input stream went stale / came back
CMD = "cmd"  # cmd/<device>/<command>: commands to services
CMD_NETFT_BIAS = "cmd/netft/bias"  # netft_ingest sends the RDT software-bias command
NETFT_CONFIG = "ft/config"  # what the Net F/T box says about its stream (netft_ingest)

LATCHED: tuple[str, ...] = (TEST_STATE, SIM_EPOCH)
"""Topics whose last message stays valid until the next one (state, not samples): published by a
:class:`loadcomp.runtime.service.LatchedPublisher`; the recorder starts every file with the last
message of each, at its original time, so every file is self-contained."""

# first path element(s) → message class
_TYPES: dict[str, type[Message]] = {
    POSE: pb.Pose,
    WRENCH: pb.Wrench,
    TEST_STATE: pb.TestState,
    TRUTH: pb.Truth,
    SIM_EPOCH: pb.SimClock,
    ESTIMATE: pb.Estimate,
    FORCE: pb.Force,
    PEAK: pb.Peak,
    DIAG: pb.Diag,
    LOG: FoxgloveLog,
    STREAM: pb.StreamState,
    CMD: pb.Command,
    NETFT_CONFIG: pb.NetFtConfig,
    REF_DEPTH: pb.RefDepth,
    REF_ACCEL: pb.RefAccel,
}


def relative(topic: str) -> str:
    """``cell1/robot/pose`` → ``robot/pose``."""
    return topic.split("/", 1)[1] if "/" in topic else topic


def message_class(topic: str) -> type[Message] | None:
    """The protobuf class of a full topic (``cell1/force/ldd`` → Force), or None if unknown."""
    rel = relative(topic)
    if rel in _TYPES:
        return _TYPES[rel]
    head = rel.split("/", 1)[0]
    return _TYPES.get(head) if head in (ESTIMATE, FORCE, PEAK, DIAG, LOG, STREAM, CMD) else None


def leaf(topic: str) -> str:
    """Last path element: the estimator or service name of ``cell1/force/ldd``."""
    return topic.rsplit("/", 1)[-1]
