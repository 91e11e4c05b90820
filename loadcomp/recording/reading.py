"""A recording's raw streams as the node's inputs, and the node settings it was made with.

The messages come from :mod:`loadcomp.recording.stored` (the ``mcap`` library, through the file's
indexes) in log-time order; here each payload is decoded with the protobuf runtime.
:func:`node_inputs` turns the raw streams a node consumes (``robot/pose``, ``ft/wrench``,
``test/state``, ``sim/truth``, ``ft/config``, ``ref/accel``) into its input chunks.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from loadcomp.processing.accel import AccelChunk
from loadcomp.processing.free_air import FreeAirReference, parse_free_air_reference
from loadcomp.processing.offline import InputWindow, NodeInputs, Reference
from loadcomp.processing.settings import NodeSettings
from loadcomp.processing.streams import PoseChunk, WrenchChunk
from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.recording.stored import (
    FREE_AIR_RECORD,
    PREFETCH_MIN_BYTES,
    RawColumns,
    Recorded,
    iter_columns,
    iter_columns_prefetched,
    iter_recorded,
    topics_of,
)
from loadcomp.runtime.config import PipelineConfig
from loadcomp.runtime.topics import (
    ESTIMATE,
    FORCE,
    NETFT_CONFIG,
    PEAK,
    POSE,
    REF_ACCEL,
    TEST_STATE,
    TRUTH,
    WRENCH,
    message_class,
    relative,
)

if TYPE_CHECKING:
    from loadcomp.processing.estimation import EstimatorConfig
    from loadcomp.runtime.calibration_file import CalibrationFile

DERIVED = (ESTIMATE + "/", FORCE + "/", PEAK + "/")
NODE_INPUTS = (POSE, WRENCH, TEST_STATE, TRUTH, NETFT_CONFIG, REF_ACCEL)


def is_derived(topic: str) -> bool:
    """A channel the node writes (``estimate/…``, ``force/…``, ``peak/…``)."""
    return relative(topic).startswith(DERIVED)


def decode(items: Iterable[Recorded]) -> list[Any]:
    """The messages of known topics, decoded (unknown topics skipped)."""
    out = []
    for r in items:
        cls = message_class(r.topic)
        if cls is not None:
            out.append(cls.FromString(r.data))
    return out


def input_window(raw: RawColumns) -> InputWindow:
    """The node's inputs among some recorded messages (others ignored), in their order."""
    names, ids, _times, payloads = raw
    kinds = [relative(t) for t in names]
    got: dict[str, list[bytes]] = {k: [] for k in NODE_INPUTS}
    lists = [got.get(k) for k in kinds]
    for k, data in zip(ids, payloads, strict=True):
        dest = lists[k]
        if dest is not None:
            dest.append(data)
    wrenches = [pb.Wrench.FromString(d) for d in got[WRENCH]]
    poses = [pb.Pose.FromString(d) for d in got[POSE]]
    truth = [pb.Truth.FromString(d) for d in got[TRUTH]]
    accel = [pb.RefAccel.FromString(d) for d in got[REF_ACCEL]]
    ref = None
    if truth:
        ref = Reference(np.array([m.recv_time_ns for m in truth], dtype=np.int64),
                        np.array([m.contact_force_n for m in truth]))
    return InputWindow([pb.TestState.FromString(d) for d in got[TEST_STATE]], ref,
                       WrenchChunk.from_messages(wrenches) if wrenches else None,
                       PoseChunk.from_messages(poses) if poses else None,
                       boxes=[pb.NetFtConfig.FromString(d) for d in got[NETFT_CONFIG]],
                       accel=AccelChunk.of(accel) if accel else None)


def node_inputs(path: str | Path) -> NodeInputs:
    """A recording's raw streams as the node's inputs (whole file; the chunks' message indexes
    skip every other topic's messages unread). Batches are decoded as they come — from a second
    process for files of :data:`PREFETCH_MIN_BYTES` or more — and joined in order: the same
    chunks as one :func:`input_window` over the whole file."""
    topics = [t for t in topics_of(path) if relative(t) in NODE_INPUTS]
    read = (iter_columns_prefetched if Path(path).stat().st_size >= PREFETCH_MIN_BYTES
            else iter_columns)
    return NodeInputs.joined(input_window(cols) for cols in read(path, topics))


def recorded_calibration(meta: dict[str, dict[str, str]]) -> CalibrationFile | None:
    """The calibration file as the run had it (its ``calibration`` record), not as the disk
    has it now; None when the run recorded none."""
    cal = meta.get("calibration", {})
    if "file_content" not in cal:
        return None
    from loadcomp.runtime.calibration_file import parse_calibration

    return parse_calibration(cal["file_content"], cal["file"])


def with_estimators(st: NodeSettings, estimators: Sequence[EstimatorConfig],
                    meta: dict[str, dict[str, str]]) -> NodeSettings:
    """A recording's settings ``st`` with ``estimators`` instead of its own: one without a
    delay, or an ``arm`` without its mode, takes the run's recorded calibration file's."""
    st = st.with_estimators(estimators)
    recorded = recorded_calibration(meta)
    return st if recorded is None else st.with_estimator_calibration(recorded)


def recorded_motions(path: str | Path) -> list[tuple[int, float, float]]:
    """The programmed motion of each running test state of a recording: (host ns, depth mm,
    rate cpm), in time order (:data:`loadcomp.processing.free_air.Motions`)."""
    out = []
    for r in iter_recorded(path, [t for t in topics_of(path) if relative(t) == TEST_STATE]):
        s = pb.TestState.FromString(r.data)
        if s.running:
            out.append((s.recv_time_ns, s.depth_mm, s.rate_cpm))
    return sorted(out)


def recorded_free_air_reference(meta: dict[str, dict[str, str]]) -> FreeAirReference | None:
    """The free-air reference file as the run had it (its :data:`~.stored.FREE_AIR_RECORD` record);
    None when the run recorded none."""
    rec = meta.get(FREE_AIR_RECORD, {})
    if "file_content" not in rec:
        return None
    return parse_free_air_reference(rec["file_content"], f"the recorded {rec.get('file', '')}")


def settings_from_metadata(meta: dict[str, dict[str, str]]) -> NodeSettings:
    """The node settings a recording was made with: its ``node`` record, else its pipeline
    with the files it names as the run read them (their records), not as the disk has them."""
    if "node" in meta and "json" in meta["node"]:
        return NodeSettings.from_description(json.loads(meta["node"]["json"]))
    if "pipeline" not in meta or "config_json" not in meta["pipeline"]:
        return NodeSettings()
    cfg = PipelineConfig.model_validate_json(meta["pipeline"]["config_json"])
    recorded = recorded_calibration(meta)
    free_air = recorded_free_air_reference(meta)
    comp, pk = cfg.compensator, cfg.peaks
    if comp.calibration is not None and recorded is not None:
        comp = comp.model_copy(update={"calibration": None})
    if pk.free_air_reference is not None and free_air is not None:
        pk = pk.model_copy(update={"free_air_reference": None})
    st = NodeSettings.from_config(cfg.model_copy(update={"compensator": comp, "peaks": pk}))
    if comp is not cfg.compensator:
        assert recorded is not None
        cal = meta["calibration"]
        st = st.with_calibration(recorded, f"{cal['file']} sha256:{cal['file_sha256']}")
    return st if pk is cfg.peaks else replace(st, free_air_reference=free_air)


__all__ = ["DERIVED", "NODE_INPUTS", "decode", "input_window", "is_derived",
           "node_inputs", "recorded_calibration", "recorded_free_air_reference", "recorded_motions",
           "settings_from_metadata", "with_estimators"]
