"""Messages as a recording stores them, read with the ``mcap`` library: metadata, topics, and
every message's topic, log time and payload bytes in log-time order (ties in file order).

A finished file is read through its indexes: only the chunks holding a wanted channel are
decompressed, and only the wanted messages are parsed (``mcap``'s Chunk, MessageIndex and Message
records) — a replay reads its raw streams without parsing the derived channels beside them, four
times as many. A file without indexes is read with ``mcap``'s own reader.

:func:`iter_columns` gives them in batches as columns (:data:`RawColumns`: a list per column, not
an object per message), which is how a replay hands them around; :func:`iter_columns_prefetched`
gives the same batches from a second process, so that parsing the file overlaps what the caller
does with them. That process is ``python -m
loadcomp.recording.stored``: it imports this module, the ``mcap`` library and nothing else of
loadcomp, so it starts in a few tens of milliseconds (a ``multiprocessing`` child would import
the caller's whole main module first: the command line, numpy, scipy, pydantic, ≈ 0.6 s).

Payloads are not decoded here: :mod:`loadcomp.recording.reading` turns them into the node's
inputs.
"""

from __future__ import annotations

import io
import json
import pickle
import subprocess
import sys
from bisect import bisect_left
from collections.abc import Iterable, Iterator, Sequence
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


RawColumns = tuple[list[str], list[int], list[int], list[bytes]]
"""Messages as columns: topics, each message's index into them, its log time (ns) and payload.
A replay hands its windows around in this form (a list per column, not an object per message)."""


def raw_columns(raw: Sequence[Recorded]) -> RawColumns:
    """``raw`` as columns, its topics in order of first appearance."""
    topics: dict[str, int] = {}
    ids = [topics.setdefault(r.topic, len(topics)) for r in raw]
    return list(topics), ids, [r.log_time for r in raw], [r.data for r in raw]


def by_first_appearance(cols: RawColumns) -> RawColumns:
    """The same messages with their topics renumbered in order of first appearance (and those
    without a message dropped): exactly what :func:`raw_columns` gives of them."""
    names, ids, times, data = cols
    seen = list(dict.fromkeys(ids))
    if seen == list(range(len(names))):
        return cols
    new = {old: k for k, old in enumerate(seen)}
    return [names[i] for i in seen], [new[i] for i in ids], times, data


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
    for topic, log_time, data in _iter_messages(path, topics):
        yield Recorded(topic, log_time, data)


_Stored = tuple[str, int, bytes]
"""A message as :func:`_iter_messages` gives it: topic, log time (ns), payload."""


def _iter_messages(path: str | Path, topics: Iterable[str] | None) -> Iterator[_Stored]:
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        indexed = summary is not None and summary.chunk_indexes and all(
            ci.message_index_offsets for ci in summary.chunk_indexes if ci.chunk_length)
        if summary is None or not indexed:
            f.seek(0)
            for _schema, channel, message in make_reader(f).iter_messages(
                    topics=None if topics is None else list(topics)):
                yield channel.topic, message.log_time, message.data
            return
        yield from _via_index(f, summary, None if topics is None else set(topics))


def _via_index(f: IO[bytes], summary: Summary, topics: set[str] | None) -> Iterator[_Stored]:
    """The module docstring's index walk: chunks by start time; a chunk's messages sorted by
    (log time, chunk, offset) and merged with those of earlier chunks it overlaps."""
    want = {cid: ch.topic for cid, ch in summary.channels.items()
            if topics is None or ch.topic in topics}
    chunks = sorted(summary.chunk_indexes,
                    key=lambda c: (c.message_start_time, c.chunk_start_offset))
    pending: list[tuple[int, int, int, str, bytes]] = []  # sorted, not yet given
    for order, ci in enumerate(chunks):
        if pending and pending[0][0] < ci.message_start_time:  # all before this chunk's start
            k = bisect_left(pending, (ci.message_start_time,))
            yield from ((p[3], p[0], p[4]) for p in pending[:k])
            del pending[:k]
        ids = [cid for cid in ci.message_index_offsets if cid in want]
        if not ids:
            continue
        f.seek(ci.chunk_start_offset + RECORD_HEAD)
        chunk = Chunk.read(ReadDataStream(f))
        stream, size = get_chunk_data_stream(chunk)
        body = io.BytesIO(stream.read(size))
        rs = ReadDataStream(body)
        items = []
        for cid in ids:
            f.seek(ci.message_index_offsets[cid] + RECORD_HEAD)
            index = MessageIndex.read(ReadDataStream(f))
            topic = want[cid]
            for _log_time, offset in index.records:
                body.seek(offset)
                rs.read1()
                msg = Message.read(rs, rs.read8())
                items.append((msg.log_time, order, offset, topic, msg.data))
        pending += items
        pending.sort()  # a sorted run per channel and the rest: timsort merges runs
    yield from ((p[3], p[0], p[4]) for p in pending)


PREFETCH_MIN_BYTES = 4 << 20
"""From this size (bytes) a whole-file read is worth a reading process
(:func:`iter_columns_prefetched`), which parses the next batch while the caller decodes this one:
its start-up and first batch cost ≈ 0.08 s (measured for replays:
:data:`loadcomp.recording.replay.PARALLEL_MIN_BYTES`)."""
PREFETCH_BATCH = 4096
"""Messages per hand-over from the reading process (one pickle on its pipe)."""
PIPE_BYTES = 1 << 20
"""The capacity asked for the pipes to and from a second process (bytes; Linux's default limit
for a process, against 64 KB without asking): the reading process stays up to ≈ 3 batches ahead
of the reader, and waits when it is further ahead — it parses faster than any caller uses
messages, so the reader finds them ready; a replay's own process hands its windows to the writing
process without waiting for each to be taken (:class:`~loadcomp.recording.writing.WriterProcess`;
a 600 s recording, 4 estimators, five pairs of runs: median 20.2 s against 23.2 s, faster in
four)."""


def _names(path: str | Path, topics: Iterable[str] | None) -> list[str]:
    return sorted(set(topics)) if topics is not None else topics_of(path)


def iter_columns(path: str | Path, topics: Iterable[str] | None = None,
                 batch: int = PREFETCH_BATCH) -> Iterator[RawColumns]:
    """:func:`iter_recorded`'s messages in batches of ``batch`` as columns; the topics are the
    ones asked for (every channel's if None), sorted, the same in every batch."""
    names = _names(path, topics)
    index = {t: i for i, t in enumerate(names)}
    ids: list[int] = []
    times: list[int] = []
    data: list[bytes] = []
    for topic, log_time, payload in _iter_messages(path, names):
        ids.append(index[topic])
        times.append(log_time)
        data.append(payload)
        if len(ids) >= batch:
            yield names, ids, times, data
            ids, times, data = [], [], []
    if ids:
        yield names, ids, times, data


def _serve(path: str, topics: list[str] | None, out: BinaryIO) -> None:
    """The reading process: the topics, pickled batches of (topic indexes, log times,
    payloads), then None — or the error that stopped it."""
    try:
        first = True
        for names, ids, times, data in iter_columns(path, topics):
            if first:
                pickle.dump(names, out, protocol=pickle.HIGHEST_PROTOCOL)
                first = False
            pickle.dump((ids, times, data), out, protocol=pickle.HIGHEST_PROTOCOL)
        if first:
            pickle.dump(_names(path, topics), out, protocol=pickle.HIGHEST_PROTOCOL)
        pickle.dump(None, out, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception as e:  # noqa: BLE001 - handed to the reader, raised there
        pickle.dump(e, out, protocol=pickle.HIGHEST_PROTOCOL)
    out.flush()


def iter_columns_prefetched(path: str | Path, topics: Iterable[str] | None = None
                            ) -> Iterator[RawColumns]:
    """:func:`iter_columns` read in a second process (the same batches): for replays on a
    machine with a spare core."""
    args = [sys.executable, "-m", __name__, str(path),
            json.dumps(None if topics is None else list(topics))]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stdin=subprocess.DEVNULL)
    assert proc.stdout is not None
    try:
        widen_pipe(proc.stdout)
        names: list[str] | None = None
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
            if names is None:
                names = item
                continue
            ids, times, data = item
            yield names, ids, times, data
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.stdout.close()
        proc.wait(timeout=5)


def widen_pipe(pipe: IO[bytes]) -> None:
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


__all__ = ["FREE_AIR_RECORD", "PREFETCH_MIN_BYTES", "RECORD_HEAD", "RawColumns", "Recorded",
           "by_first_appearance", "iter_columns", "iter_columns_prefetched", "iter_recorded",
           "payloads_by_topic", "raw_columns", "read_metadata", "topics_of", "widen_pipe"]


if __name__ == "__main__":
    _serve(sys.argv[1], json.loads(sys.argv[2]), sys.stdout.buffer)
