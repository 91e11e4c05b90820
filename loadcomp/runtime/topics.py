"""The key-expression / MCAP-topic contract: which message type lives on which topic.

Topics are ``<cell>/<path>``; Zenoh key expressions and MCAP topics are the same strings.
"""

from __future__ import annotations

import functools

from foxglove_schemas_protobuf.Log_pb2 import Log as FoxgloveLog
from google.protobuf.message import Message

from loadcomp.proto import loadcomp_pb2 as pb

POSE = "robot/pose"
WRENCH = "ft/wrench"
WRENCHES = "ft/wrenches"  # bus only: WrenchBatch, recorded and relayed as ft/wrench per record
TEST_STATE = "test/state"
TRUTH = "sim/truth"
SIM_EPOCH = "sim/epoch"
REF_DEPTH = "ref/depth"  # the lab's interferometer on the tool
REF_DEPTHS = "ref/depths"  # bus only: RefDepthBatch, recorded and relayed as ref/depth per sample
REF_ACCEL = "ref/accel"  # the lab's accelerometer on the tool
ESTIMATE = "estimate"  # estimate/<estimator>
ESTIMATES = "estimates"  # bus only: EstimateBatch, recorded as estimate/<estimator> each
FORCE = "force"  # force/<estimator>
FORCES = "forces"  # bus only: ForceBatch (every estimator's), recorded as force/<estimator> each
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
    WRENCHES: pb.WrenchBatch,
    TEST_STATE: pb.TestState,
    TRUTH: pb.Truth,
    SIM_EPOCH: pb.SimClock,
    ESTIMATE: pb.Estimate,
    ESTIMATES: pb.EstimateBatch,
    FORCE: pb.Force,
    FORCES: pb.ForceBatch,
    PEAK: pb.Peak,
    DIAG: pb.Diag,
    LOG: FoxgloveLog,
    STREAM: pb.StreamState,
    CMD: pb.Command,
    NETFT_CONFIG: pb.NetFtConfig,
    REF_DEPTH: pb.RefDepth,
    REF_DEPTHS: pb.RefDepthBatch,
    REF_ACCEL: pb.RefAccel,
}


@functools.lru_cache(maxsize=4096)
def relative(topic: str) -> str:
    """``cell1/robot/pose`` → ``robot/pose`` (cached: a replay asks it of every message, about
    2.5 million times for an hour of cell, of a few dozen topics)."""
    return topic.split("/", 1)[1] if "/" in topic else topic


def message_class(topic: str) -> type[Message] | None:
    """The protobuf class of a full topic (``cell1/force/ldd`` → Force), or None if unknown."""
    rel = relative(topic)
    if rel in _TYPES:
        return _TYPES[rel]
    head = rel.split("/", 1)[0]
    return _TYPES.get(head) if head in (ESTIMATE, FORCE, PEAK, DIAG, LOG, STREAM, CMD) else None


BATCHES = (pb.WrenchBatch, pb.ForceBatch, pb.EstimateBatch, pb.RefDepthBatch)
"""The bus-only batch messages (:func:`unbatched` splits them; never recorded as such)."""


def unbatched(topic: str, msg: Message) -> list[tuple[str, Message]]:
    """The per-sample messages a bus-only batch stands for, each on the topic it is recorded
    under (``cell1/ft/wrenches`` → ``cell1/ft/wrench`` × n, ``cell1/ref/depths`` →
    ``cell1/ref/depth`` × n; ``cell1/estimates`` and ``cell1/forces`` →
    ``cell1/estimate/<its estimator>``, ``cell1/force/<its estimator>`` each); any other message:
    itself."""
    if isinstance(msg, pb.WrenchBatch):
        key = topic.rsplit("/", 1)[0] + "/" + WRENCH.rsplit("/", 1)[1]
        return [(key, w) for w in msg.wrenches]
    if isinstance(msg, pb.RefDepthBatch):
        key = topic.rsplit("/", 1)[0] + "/" + REF_DEPTH.rsplit("/", 1)[1]
        return [(key, d) for d in msg.samples]
    if isinstance(msg, pb.ForceBatch):
        cell = topic.partition("/")[0]
        return [(f"{cell}/{FORCE}/{f.estimator}", f) for f in msg.forces]
    if isinstance(msg, pb.EstimateBatch):
        cell = topic.partition("/")[0]
        return [(f"{cell}/{ESTIMATE}/{e.estimator}", e) for e in msg.estimates]
    return [(topic, msg)]


def batch_topic(rel: str) -> str | None:
    """The bus-only batch topic that carries a per-sample topic, relative to the cell
    (``ft/wrench`` → ``ft/wrenches``, ``ref/depth`` → ``ref/depths``, ``force/…`` → ``forces``,
    ``estimate/…`` → ``estimates``), or None."""
    if rel == WRENCH:
        return WRENCHES
    if rel == REF_DEPTH:
        return REF_DEPTHS
    if rel.startswith(FORCE + "/"):
        return FORCES
    if rel.startswith(ESTIMATE + "/"):
        return ESTIMATES
    return None


def leaf(topic: str) -> str:
    """Last path element: the estimator or service name of ``cell1/force/ldd``."""
    return topic.rsplit("/", 1)[-1]
