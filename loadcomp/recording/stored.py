"""Messages as a recording stores them, read with the ``mcap`` library: metadata, topics, and
every message's topic, log time and payload bytes in log-time order (ties in file order).

A finished file is read through its indexes: only the chunks holding a wanted channel are
decompressed, and only the wanted messages are parsed (``mcap``'s Chunk, MessageIndex and Message
records) — a replay reads its raw streams without parsing the derived channels beside them, four
times as many. A file without indexes is read with ``mcap``'s own reader.

:func:`iter_recorded_prefetched` gives the same messages from a second process, so that parsing
the file overlaps what the caller does with them. That process is ``python -m
loadcomp.recording.stored``: it imports this module, the ``mcap`` library and nothing else of
loadcomp, so it starts in a few tens of milliseconds (a ``multiprocessing`` child would import
the caller's whole main module first: the command line, numpy, scipy, pydantic, ≈ 0.6 s).

Payloads are not decoded here: :mod:`loadcomp.recording.reading` turns them into the node's
inputs.
"""

from __future__ import annotations

import heapq
import io
import json
import pickle
import subprocess
import sys
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, BinaryIO

from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, Message, MessageIndex
from mcap.stream_reader import get_chunk_data_stream
from mcap.summary import Summary

FREE_AIR_RECORD = "free_air_reference"
"""The metadata record of the free-air reference file a run used (``peaks.free_air_reference``):
its path, sha256 and content (written by the recorder, read by
:func:`loadcomp.recording.reading.recorded_free_air_reference`)."""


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
"""Messages per hand-over from the reading process (one pickle on its pipe)."""
PIPE_BYTES = 1 << 20
"""The pipe's capacity asked for (bytes; Linux's default limit for a process): the reading
process stays up to ≈ 3 batches ahead of the reader, and waits when it is further ahead — it
parses faster than any caller uses messages, so the reader finds them ready."""


def _serve(path: str, topics: list[str] | None, out: BinaryIO) -> None:
    """The reading process: pickled batches of (topic, log_time, data), then None — or the
    error that stopped it."""
    try:
        batch: list[tuple[str, int, bytes]] = []
        for r in iter_recorded(path, topics):
            batch.append((r.topic, r.log_time, r.data))
            if len(batch) >= PREFETCH_BATCH:
                pickle.dump(batch, out, protocol=pickle.HIGHEST_PROTOCOL)
                batch = []
        pickle.dump(batch, out, protocol=pickle.HIGHEST_PROTOCOL)
        pickle.dump(None, out, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception as e:  # noqa: BLE001 - handed to the reader, raised there
        pickle.dump(e, out, protocol=pickle.HIGHEST_PROTOCOL)
    out.flush()


def iter_recorded_prefetched(path: str | Path, topics: Iterable[str] | None = None
                             ) -> Iterator[Recorded]:
    """:func:`iter_recorded` read in a second process (the same messages in the same order):
    for replays on a machine with a spare core."""
    args = [sys.executable, "-m", __name__, str(path),
            json.dumps(None if topics is None else list(topics))]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stdin=subprocess.DEVNULL)
    assert proc.stdout is not None
    try:
        _widen(proc.stdout)
        while True:
            try:
                item = pickle.load(proc.stdout)
            except EOFError:
                raise RuntimeError(f"{path}: the reading process stopped without finishing "
                                   f"(exit code {proc.wait()})") from None
            if item is None:
                return
            if isinstance(item, Exception):
                raise item
            for topic, log_time, data in item:
                yield Recorded(topic, log_time, data)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.stdout.close()
        proc.wait(timeout=5)


def _widen(pipe: IO[bytes]) -> None:
    """Ask for :data:`PIPE_BYTES` of pipe (Linux); elsewhere, or refused, the default stays."""
    try:
        import fcntl

        fcntl.fcntl(pipe.fileno(), fcntl.F_SETPIPE_SZ, PIPE_BYTES)  # type: ignore[attr-defined]
    except (ImportError, AttributeError, OSError):
        pass


def payloads_by_topic(path: str | Path, topics: Iterable[str] | None = None
                      ) -> dict[str, list[bytes]]:
    """Every payload per topic, in log order."""
    out: dict[str, list[bytes]] = {}
    for r in iter_recorded(path, topics):
        out.setdefault(r.topic, []).append(r.data)
    return out


__all__ = ["FREE_AIR_RECORD", "RECORD_HEAD", "Recorded", "iter_recorded",
           "iter_recorded_prefetched", "payloads_by_topic", "read_metadata", "topics_of"]


if __name__ == "__main__":
    _serve(sys.argv[1], json.loads(sys.argv[2]), sys.stdout.buffer)
