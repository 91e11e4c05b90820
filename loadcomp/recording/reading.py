"""Reading recordings with the ``mcap`` library: metadata, messages in log order, node inputs.

Messages come in log-time order, ties in file order; each payload is decoded with the protobuf
runtime. A finished file is read through its indexes: only the chunks holding a wanted channel are
decompressed, and only the wanted messages are parsed (``mcap``'s Chunk, MessageIndex and Message
records) — a replay reads its raw streams without parsing the derived channels beside them, four
times as many. A file without indexes is read with ``mcap``'s own reader;
:func:`iter_recorded_prefetched` gives the same from a second process (long replays).
:func:`node_inputs` turns the raw streams a node consumes (``robot/pose``, ``ft/wrench``,
``test/state``, ``sim/truth``) into its input chunks.
"""

from __future__ import annotations

import heapq
import io
import json
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, Message, MessageIndex
from mcap.stream_reader import get_chunk_data_stream
from mcap.summary import Summary

from loadcomp.processing.accel import AccelChunk
from loadcomp.processing.offline import InputWindow, NodeInputs, Reference
from loadcomp.processing.settings import NodeSettings
from loadcomp.processing.streams import PoseChunk, WrenchChunk, concat
from loadcomp.proto import loadcomp_pb2 as pb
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

DERIVED = (ESTIMATE + "/", FORCE + "/", PEAK + "/")
NODE_INPUTS = (POSE, WRENCH, TEST_STATE, TRUTH, NETFT_CONFIG, REF_ACCEL)


def is_derived(topic: str) -> bool:
    """A channel the node writes (``estimate/…``, ``force/…``, ``peak/…``)."""
    return relative(topic).startswith(DERIVED)


@dataclass(frozen=True, slots=True)
class Recorded:
    """One message as stored: topic, MCAP log time (ns), serialized payload."""

    topic: str
    log_time: int
    data: bytes


def read_metadata(path: str | Path) -> dict[str, dict[str, str]]:
    """Metadata records of a file by name (the last of a name wins)."""
    out: dict[str, dict[str, str]] = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        try:
            for rec in reader.iter_metadata():
                out[rec.name] = dict(rec.metadata)
        except Exception:  # noqa: BLE001 - no summary: scan the file
            f.seek(0)
            from mcap.records import Metadata
            from mcap.stream_reader import StreamReader

            for r in StreamReader(f).records:
                if isinstance(r, Metadata):
                    out[r.name] = dict(r.metadata)
    return out


def topics_of(path: str | Path) -> list[str]:
    """Every channel's topic (from the summary)."""
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    if summary is None:
        return sorted({m.topic for m in iter_recorded(path)})
    return sorted({c.topic for c in summary.channels.values()})


RECORD_HEAD = 9
"""An MCAP record starts with its opcode (1 byte) and length (8 bytes)."""


def iter_recorded(path: str | Path, topics: Iterable[str] | None = None
                  ) -> Iterator[Recorded]:
    """Every message (of ``topics``, all if None) in log-time order, ties in file order."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        indexed = summary is not None and summary.chunk_indexes and all(
            ci.message_index_offsets for ci in summary.chunk_indexes if ci.chunk_length)
        if summary is None or not indexed:
            f.seek(0)
            for _schema, channel, message in make_reader(f).iter_messages(
                    topics=None if topics is None else list(topics)):
                yield Recorded(channel.topic, message.log_time, message.data)
            return
        yield from _via_index(f, summary, None if topics is None else set(topics))


def _via_index(f: IO[bytes], summary: Summary, topics: set[str] | None) -> Iterator[Recorded]:
    """The module docstring's index walk: chunks by start time, a heap across overlaps."""
    want = {cid: ch.topic for cid, ch in summary.channels.items()
            if topics is None or ch.topic in topics}
    chunks = sorted(summary.chunk_indexes,
                    key=lambda c: (c.message_start_time, c.chunk_start_offset))
    heap: list[tuple[int, int, int, Recorded]] = []
    for order, ci in enumerate(chunks):
        while heap and heap[0][0] < ci.message_start_time:
            yield heapq.heappop(heap)[3]
        ids = [cid for cid in ci.message_index_offsets if cid in want]
        if not ids:
            continue
        f.seek(ci.chunk_start_offset + RECORD_HEAD)
        chunk = Chunk.read(ReadDataStream(f))
        stream, size = get_chunk_data_stream(chunk)
        body = io.BytesIO(stream.read(size))
        rs = ReadDataStream(body)
        for cid in ids:
            f.seek(ci.message_index_offsets[cid] + RECORD_HEAD)
            index = MessageIndex.read(ReadDataStream(f))
            topic = want[cid]
            for _log_time, offset in index.records:
                body.seek(offset)
                rs.read1()
                msg = Message.read(rs, rs.read8())
                heapq.heappush(heap, (msg.log_time, order, offset,
                                      Recorded(topic, msg.log_time, msg.data)))
    while heap:
        yield heapq.heappop(heap)[3]


PREFETCH_BATCH = 4096
"""Messages per hand-over from :func:`iter_recorded_prefetched`'s reading process."""
PREFETCH_AHEAD = 64
"""Batches the reading process may be ahead of the reader (≈ 0.26 M messages): enough to read
on while the reader works through a whole replay window."""


def _read_into(path: str, topics: list[str] | None, queue: Any) -> None:
    """The reading process of :func:`iter_recorded_prefetched`: batches, then None (or the
    error that stopped it)."""
    try:
        batch: list[tuple[str, int, bytes]] = []
        for r in iter_recorded(path, topics):
            batch.append((r.topic, r.log_time, r.data))
            if len(batch) >= PREFETCH_BATCH:
                queue.put(batch)
                batch = []
        queue.put(batch)
        queue.put(None)
    except Exception as e:  # noqa: BLE001 - handed to the reader, raised there
        queue.put(e)


def iter_recorded_prefetched(path: str | Path, topics: Iterable[str] | None = None
                             ) -> Iterator[Recorded]:
    """:func:`iter_recorded` read in a second process (the same messages in the same order),
    up to :data:`PREFETCH_AHEAD` batches ahead, so that parsing the file's records overlaps
    what the caller does with them: for long replays on a machine with a spare core (``bench
    replay``)."""
    import multiprocessing
    import queue as queue_mod

    ctx = multiprocessing.get_context("spawn")  # no fork of a process that may hold threads
    q = ctx.Queue(maxsize=PREFETCH_AHEAD)
    proc = ctx.Process(target=_read_into, name="loadcomp-read",
                       args=(str(path), None if topics is None else list(topics), q),
                       daemon=True)
    proc.start()
    try:
        while True:
            try:
                item = q.get(timeout=1.0)
            except queue_mod.Empty:
                if proc.is_alive():
                    continue
                raise RuntimeError(f"{path}: the reading process stopped without finishing "
                                   f"(exit code {proc.exitcode})") from None
            if item is None:
                return
            if isinstance(item, Exception):
                raise item
            for topic, log_time, data in item:
                yield Recorded(topic, log_time, data)
    finally:
        if proc.is_alive():
            proc.kill()
        proc.join(timeout=5)
        q.close()


def payloads_by_topic(path: str | Path, topics: Iterable[str] | None = None
                      ) -> dict[str, list[bytes]]:
    """Every payload per topic, in log order."""
    out: dict[str, list[bytes]] = {}
    for r in iter_recorded(path, topics):
        out.setdefault(r.topic, []).append(r.data)
    return out


def decode(items: Iterable[Recorded]) -> list[Any]:
    """The messages of known topics, decoded (unknown topics skipped)."""
    out = []
    for r in items:
        cls = message_class(r.topic)
        if cls is not None:
            out.append(cls.FromString(r.data))
    return out


def input_window(items: Sequence[Recorded]) -> InputWindow:
    """The node's inputs among some recorded messages (others ignored), in their order."""
    poses: list[pb.Pose] = []
    wrenches: list[pb.Wrench] = []
    states: list[pb.TestState] = []
    truth: list[pb.Truth] = []
    boxes: list[pb.NetFtConfig] = []
    accel: list[pb.RefAccel] = []
    for r in items:
        rel = relative(r.topic)
        if rel == WRENCH:
            wrenches.append(pb.Wrench.FromString(r.data))
        elif rel == POSE:
            poses.append(pb.Pose.FromString(r.data))
        elif rel == TEST_STATE:
            states.append(pb.TestState.FromString(r.data))
        elif rel == TRUTH:
            truth.append(pb.Truth.FromString(r.data))
        elif rel == NETFT_CONFIG:
            boxes.append(pb.NetFtConfig.FromString(r.data))
        elif rel == REF_ACCEL:
            accel.append(pb.RefAccel.FromString(r.data))
    ref = None
    if truth:
        ref = Reference(np.array([m.recv_time_ns for m in truth], dtype=np.int64),
                        np.array([m.contact_force_n for m in truth]))
    return InputWindow(states, ref, WrenchChunk.from_messages(wrenches) if wrenches else None,
                       PoseChunk.from_messages(poses) if poses else None, boxes=boxes,
                       accel=AccelChunk.of(accel) if accel else None)


def node_inputs(path: str | Path) -> NodeInputs:
    """A recording's raw streams as the node's inputs (whole file; the chunks' message indexes
    skip every other topic's messages unread)."""
    w = input_window(list(iter_recorded(
        path, [t for t in topics_of(path) if relative(t) in NODE_INPUTS])))
    empty_p = concat(PoseChunk, [])
    empty_w = concat(WrenchChunk, [])
    return NodeInputs(w.pose if w.pose is not None else empty_p,
                      w.wrench if w.wrench is not None else empty_w, w.states, w.reference,
                      w.boxes, w.accel)


def settings_from_metadata(meta: dict[str, dict[str, str]]) -> NodeSettings:
    """The node settings a recording was made with: its ``node`` record, else its pipeline."""
    if "node" in meta and "json" in meta["node"]:
        return NodeSettings.from_description(json.loads(meta["node"]["json"]))
    if "pipeline" in meta and "config_json" in meta["pipeline"]:
        cfg = PipelineConfig.model_validate_json(meta["pipeline"]["config_json"])
        cal = meta.get("calibration", {})
        if cfg.compensator.calibration is not None and "file_content" in cal:
            # the calibration file as the run had it, not as the disk has it now
            from loadcomp.runtime.calibration_file import parse_calibration

            comp = cfg.compensator.model_copy(update={"calibration": None})
            st = NodeSettings.from_config(cfg.model_copy(update={"compensator": comp}))
            return st.with_calibration(parse_calibration(cal["file_content"], cal["file"]),
                                       f"{cal['file']} sha256:{cal['file_sha256']}")
        return NodeSettings.from_config(cfg)
    return NodeSettings()


__all__ = ["DERIVED", "NODE_INPUTS", "Recorded", "decode", "input_window", "is_derived",
           "iter_recorded", "iter_recorded_prefetched", "node_inputs", "payloads_by_topic",
           "read_metadata", "settings_from_metadata", "topics_of"]
