"""``loadcomp replay``: recorded raw streams → the same node code → a new MCAP, and the fast I/O.

Replay reads the raw streams of a recording (``robot/pose``, ``ft/wrench``, ``test/state``,
``sim/truth``) in log-time order (ties in file order), runs them through the node the live
services run (:mod:`loadcomp.processing.node`: the streaming
:class:`~loadcomp.processing.node.ProcessingNode`, or its
vectorised twin :func:`~loadcomp.processing.node.run_batch`, which gives the same numbers and is
used
unless a wait bound was hit in the recording), and writes a new file: every raw channel copied
byte for byte (data, log and publish times, sequence, channel id), new ``estimate/``, ``force/``
and ``peak/`` channels per estimator, and a ``replay`` metadata record (source file,
estimators, parameters, engine). No network, no wall clock: two replays of a file write
identical message data.

Speed (100× real time for four estimators over an hour: 3.6 M wrenches, 0.9 M poses, 18 M
output messages) needs I/O without a Python call per message:

- :class:`ColumnCodec`: protobuf (proto3) encoding and decoding of whole columns with numpy,
  wire-identical to the upb runtime (fields in number order; a default value omitted — a double
  only when all its bits are zero —; varints; packed repeated doubles; explicit presence).
  Decoding groups messages by byte layout (field tags and lengths at fixed offsets, verified for
  every message) and reads each field of a group with one gather; what no layout covers is
  parsed field by field, still vectorised.
- :func:`read_file`: chunks decompressed once, messages located through the file's message
  indexes (payloads are views into the decompressed chunks, no copy).
- :class:`FastWriter`: records and chunks assembled with numpy (message and chunk indexes,
  statistics, summary offsets), chunks of raw channels copied verbatim when they hold nothing
  else; readable by ``mcap``'s own reader and Foxglove (chunks of different channels may
  overlap in time, which MCAP allows; readers merge by log time).
"""

from __future__ import annotations

import json
import os
import struct
import zlib
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
from google.protobuf.descriptor import Descriptor, FieldDescriptor
from google.protobuf.message import Message
from numpy.typing import NDArray

from loadcomp.recording.mcapio import file_descriptor_set
from loadcomp.runtime.topics import message_class

U8 = NDArray[np.uint8]
IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL = 0x01, 0x02, 0x03, 0x04
OP_MESSAGE, OP_CHUNK, OP_MESSAGE_INDEX, OP_CHUNK_INDEX = 0x05, 0x06, 0x07, 0x08
OP_STATISTICS, OP_METADATA, OP_METADATA_INDEX = 0x0B, 0x0C, 0x0D
OP_SUMMARY_OFFSET, OP_DATA_END = 0x0E, 0x0F
MSG_HEADER = 31  # opcode 1 + length 8 + channel 2 + sequence 4 + log 8 + publish 8
ZSTD_LEVEL = -1
"""zstd's fast mode: 0.63 of the size at 530 MB/s (level 1: 0.60 at 390 MB/s)."""
COMPRESS_THREADS = min(2, os.cpu_count() or 1)
"""Threads compressing chunks of one write (zstd releases the GIL)."""
DERIVED = ("estimate/", "force/", "peak/")


# =========================================================================== codec
def _varint_bytes(value: int) -> bytes:
    out = bytearray()
    v = value & ((1 << 64) - 1)
    while True:
        b = v & 0x7F
        v >>= 7
        if v:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)


def _varint_matrix(u: NDArray[np.uint64]) -> tuple[U8, IntArray]:
    """Varint bytes of uint64 values: an (n, L) matrix (L = the longest) and the byte counts."""
    n = len(u)
    if n == 0:
        return np.zeros((0, 1), dtype=np.uint8), np.zeros(0, dtype=np.int64)
    top = int(u.max())
    width = max(1, (top.bit_length() + 6) // 7)
    length = np.ones(n, dtype=np.int64)
    mat = np.empty((n, width), dtype=np.uint8)
    part = u.copy()
    for k in range(width):
        mat[:, k] = (part & np.uint64(0x7F)).astype(np.uint8)
        part >>= np.uint64(7)
        if k + 1 < width:
            nz = part != 0
            length += nz
            mat[:, k] |= nz.astype(np.uint8) << 7
    return mat, length


@dataclass
class Part:
    """One field's bytes for n messages: (n, w) matrix, row i uses its first length[i] bytes."""

    mat: U8
    length: IntArray

    def rows(self, idx: IntArray) -> Part:
        n = len(self.length)
        if len(idx) == n and n and int(idx[0]) == 0 and int(idx[-1]) == n - 1 and \
                bool(np.all(np.diff(idx) == 1)):
            return self
        return Part(self.mat[idx], self.length[idx])


def assemble(parts: Sequence[Part]) -> tuple[U8, IntArray]:
    """Concatenate the parts of every row: (all bytes, row offsets of length n + 1)."""
    n = len(parts[0].length) if parts else 0
    if not parts or n == 0:
        return np.zeros(0, dtype=np.uint8), np.zeros(n + 1, dtype=np.int64)
    width = sum(p.mat.shape[1] for p in parts)
    mat = np.empty((n, width), dtype=np.uint8)
    mask = np.empty((n, width), dtype=bool)
    total = np.zeros(n, dtype=np.int64)
    o = 0
    for p in parts:
        w = p.mat.shape[1]
        mat[:, o:o + w] = p.mat
        ln = p.length
        lo, hi = int(ln.min()), int(ln.max())
        if lo == hi == w:
            mask[:, o:o + w] = True
        elif lo == hi == 0:
            mask[:, o:o + w] = False
        else:
            mask[:, o:o + w] = np.arange(w)[None, :] < ln[:, None]
        total += ln
        o += w
    offs = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(total, out=offs[1:])
    return mat[mask], offs


_VARINT = {FieldDescriptor.TYPE_INT64, FieldDescriptor.TYPE_UINT64, FieldDescriptor.TYPE_INT32,
           FieldDescriptor.TYPE_UINT32, FieldDescriptor.TYPE_BOOL, FieldDescriptor.TYPE_ENUM}
_SIGNED = {FieldDescriptor.TYPE_INT64, FieldDescriptor.TYPE_INT32, FieldDescriptor.TYPE_ENUM}


def _wire(f: FieldDescriptor) -> int:
    if f.is_repeated:
        return 2
    if f.type in (FieldDescriptor.TYPE_DOUBLE, FieldDescriptor.TYPE_FIXED64,
                  FieldDescriptor.TYPE_SFIXED64):
        return 1
    if f.type in (FieldDescriptor.TYPE_FLOAT, FieldDescriptor.TYPE_FIXED32,
                  FieldDescriptor.TYPE_SFIXED32):
        return 5
    if f.type in (FieldDescriptor.TYPE_STRING, FieldDescriptor.TYPE_BYTES,
                  FieldDescriptor.TYPE_MESSAGE):
        return 2
    return 0


class ColumnCodec:
    """Encode/decode many messages of one protobuf type at once (module docstring)."""

    def __init__(self, descriptor: Descriptor) -> None:
        self.descriptor = descriptor
        self.fields = sorted(descriptor.fields, key=lambda f: f.number)
        self.by_number = {f.number: f for f in self.fields}
        self.by_name = {f.name: f for f in self.fields}

    # -- encoding --------------------------------------------------------------------------
    def part(self, name: str, n: int, col: Any, present: NDArray[np.bool_] | None = None
             ) -> Part | None:
        """Bytes of field ``name`` for n messages (None: absent everywhere). ``col``: n values;
        (n, k) for a repeated double; a str/bytes constant for a string. ``present``: rows that
        have an explicit-presence field."""
        f = self.by_name[name]
        tb = np.frombuffer(_varint_bytes((f.number << 3) | _wire(f)), dtype=np.uint8)
        nt = len(tb)
        if f.is_repeated:
            arr = np.ascontiguousarray(np.asarray(col, dtype=np.float64))
            if arr.ndim != 2 or f.type != FieldDescriptor.TYPE_DOUBLE:
                raise TypeError(f"{name}: only packed repeated doubles are supported")
            k = arr.shape[1]
            if k == 0:
                return None
            head = np.concatenate([tb, np.frombuffer(_varint_bytes(8 * k), dtype=np.uint8)])
            mat = np.empty((n, len(head) + 8 * k), dtype=np.uint8)
            mat[:, :len(head)] = head
            mat[:, len(head):] = arr.view(np.uint8).reshape(n, 8 * k)
            return Part(mat, np.full(n, mat.shape[1], dtype=np.int64))
        if f.type in (FieldDescriptor.TYPE_STRING, FieldDescriptor.TYPE_BYTES):
            raw = col.encode() if isinstance(col, str) else bytes(col)
            if not raw:
                return None
            head = np.concatenate([tb, np.frombuffer(_varint_bytes(len(raw)), np.uint8),
                                   np.frombuffer(raw, np.uint8)])
            return Part(np.broadcast_to(head, (n, len(head))),
                        np.full(n, len(head), dtype=np.int64))
        explicit = f.has_presence and present is not None
        if f.type == FieldDescriptor.TYPE_DOUBLE:
            arr = np.ascontiguousarray(np.asarray(col, dtype=np.float64))
            mat = np.empty((n, nt + 8), dtype=np.uint8)
            mat[:, :nt] = tb
            mat[:, nt:] = arr.view(np.uint8).reshape(n, 8)
            on = present if explicit and present is not None else arr.view(np.uint64) != 0
            return Part(mat, np.where(on, nt + 8, 0).astype(np.int64))
        if f.type in _VARINT:
            arr = np.asarray(col)
            if f.type == FieldDescriptor.TYPE_BOOL:
                u = arr.astype(bool).astype(np.uint64)
            elif f.type in _SIGNED:
                u = arr.astype(np.int64).view(np.uint64)
            else:
                u = arr.astype(np.uint64)
            vm, vl = _varint_matrix(u)
            mat = np.empty((n, nt + vm.shape[1]), dtype=np.uint8)
            mat[:, :nt] = tb
            mat[:, nt:] = vm
            on = present if explicit and present is not None else u != 0
            return Part(mat, np.where(on, nt + vl, 0).astype(np.int64))
        raise TypeError(f"{name}: field type {f.type} not supported by ColumnCodec")

    def parts(self, n: int, columns: dict[str, Any],
              present: dict[str, NDArray[np.bool_]] | None = None) -> list[Part]:
        """Parts of the given columns, in field-number order."""
        out = []
        for f in self.fields:
            if f.name in columns:
                p = self.part(f.name, n, columns[f.name],
                              None if present is None else present.get(f.name))
                if p is not None:
                    out.append(p)
        return out

    def encode_bytes(self, n: int, columns: dict[str, Any],
                     present: dict[str, NDArray[np.bool_]] | None = None
                     ) -> tuple[U8, IntArray]:
        """Serialize n messages: (concatenated payloads, offsets of length n + 1)."""
        parts = self.parts(n, columns, present)
        if not parts:
            return np.zeros(0, dtype=np.uint8), np.zeros(n + 1, dtype=np.int64)
        return assemble(parts)

    # -- decoding --------------------------------------------------------------------------
    def decode(self, buf: U8, starts: IntArray, ends: IntArray, names: Sequence[str]
               ) -> dict[str, NDArray[Any]]:
        """Scalar fields ``names`` of the messages ``buf[starts[i]:ends[i]]`` (defaults where
        absent): int64 for integer types, bool, float64."""
        n = len(starts)
        want = {self.by_name[nm].number: nm for nm in names}
        out: dict[str, NDArray[Any]] = {}
        for nm in names:
            f = self.by_name[nm]
            dt = np.float64 if f.type == FieldDescriptor.TYPE_DOUBLE else (
                np.bool_ if f.type == FieldDescriptor.TYPE_BOOL else np.int64)
            out[nm] = np.zeros(n, dtype=dt)
        if n == 0:
            return out
        padded = buf
        starts = starts.astype(np.int64)
        ends = ends.astype(np.int64)
        remaining = np.arange(n, dtype=np.int64)
        for _ in range(48):
            if len(remaining) == 0:
                break
            r0 = int(remaining[0])
            layout = _parse_layout(bytes(padded[starts[r0]:ends[r0]]))
            if layout is None:
                break
            ln = int(ends[r0] - starts[r0])
            cand = remaining[(ends[remaining] - starts[remaining]) == ln]
            mat = rows_of(padded, starts[cand], ln)
            ok = (mat[:, layout.exact_pos] == layout.exact_val).all(axis=1)
            if len(layout.cont_pos):
                ok &= (mat[:, layout.cont_pos] >= 0x80).all(axis=1)
            if len(layout.term_pos):
                ok &= (mat[:, layout.term_pos] < 0x80).all(axis=1)
            rows = cand[ok]
            if len(rows) == 0:
                break
            if not ok.all():
                mat = mat[ok]
            for num, pos, wt, vlen in layout.values:
                if num not in want:
                    continue
                nm = want[num]
                raw = mat[:, pos:pos + vlen]
                if wt == 1:
                    out[nm][rows] = np.ascontiguousarray(raw).view("<f8")[:, 0]
                else:
                    v = np.zeros(len(rows), dtype=np.uint64)
                    for k in range(vlen):
                        v |= (raw[:, k] & 0x7F).astype(np.uint64) << np.uint64(7 * k)
                    self._put(out[nm], rows, v)
            keep = np.ones(len(remaining), dtype=bool)
            keep[np.searchsorted(remaining, rows)] = False
            remaining = remaining[keep]
        if len(remaining):  # compact copy with padding for the field-by-field parser
            sub, offs = gather(buf, starts[remaining], ends[remaining])
            sub = np.concatenate([sub, np.zeros(16, dtype=np.uint8)])
            self._decode_generic(sub, offs[:-1], offs[1:], remaining, want, out)
        return out

    @staticmethod
    def _put(col: NDArray[Any], rows: IntArray, v: NDArray[np.uint64]) -> None:
        if col.dtype == np.bool_:
            col[rows] = v != 0
        else:
            col[rows] = v.view(np.int64)

    def _decode_generic(self, padded: U8, pos: IntArray, end: IntArray, rows: IntArray,
                        want: dict[int, str], out: dict[str, NDArray[Any]]) -> None:
        pos = pos.copy()
        while len(rows):
            tag, tl = _read_varints(padded, pos)
            pos = pos + tl
            wt = (tag & np.uint64(7)).astype(np.int64)
            num = (tag >> np.uint64(3)).astype(np.int64)
            adv = np.zeros(len(rows), dtype=np.int64)
            m0 = wt == 0
            if m0.any():
                v, vl = _read_varints(padded, pos[m0])
                adv[m0] = vl
                for fnum, nm in want.items():
                    sel = num[m0] == fnum
                    if sel.any():
                        self._put(out[nm], rows[m0][sel], v[sel])
            m1 = wt == 1
            if m1.any():
                raw = rows_of(padded, pos[m1], 8)
                v = np.ascontiguousarray(raw).view("<u8")[:, 0]
                adv[m1] = 8
                for fnum, nm in want.items():
                    sel = num[m1] == fnum
                    if sel.any():
                        out[nm][rows[m1][sel]] = v[sel].view(np.float64)
            m2 = wt == 2
            if m2.any():
                ln, ll = _read_varints(padded, pos[m2])
                adv[m2] = ll + ln.astype(np.int64)
            m5 = wt == 5
            adv[m5] = 4
            if (~(m0 | m1 | m2 | m5)).any():
                raise ValueError("malformed protobuf payload (wire type 3/4/6/7)")
            pos = pos + adv
            keep = pos < end
            pos, end, rows = pos[keep], end[keep], rows[keep]


@dataclass
class _Layout:
    checks: list[tuple[int, int]]  # (offset, byte): exact; −1: bit 7 set; −2: bit 7 clear
    values: list[tuple[int, int, int, int]]  # (field number, value offset, wire type, length)

    def __post_init__(self) -> None:
        ex = [(p, b) for p, b in self.checks if b >= 0]
        self.exact_pos = np.array([p for p, _ in ex], dtype=np.int64)
        self.exact_val = np.array([b for _, b in ex], dtype=np.uint8)
        self.cont_pos = np.array([p for p, b in self.checks if b == -1], dtype=np.int64)
        self.term_pos = np.array([p for p, b in self.checks if b == -2], dtype=np.int64)


def _parse_layout(msg: bytes) -> _Layout | None:
    """Byte layout of one message: which bytes identify it, where its values are."""
    checks: list[tuple[int, int]] = []
    values: list[tuple[int, int, int, int]] = []
    p = 0
    n = len(msg)

    def varint(at: int) -> tuple[int, int]:
        v = 0
        k = 0
        while True:
            if at + k >= n:
                raise ValueError
            b = msg[at + k]
            v |= (b & 0x7F) << (7 * k)
            k += 1
            if not b & 0x80:
                return v, k

    try:
        while p < n:
            tag, tl = varint(p)
            for k in range(tl):
                checks.append((p + k, msg[p + k]))
            p += tl
            wt, num = tag & 7, tag >> 3
            if wt == 0:
                _, vl = varint(p)
                for k in range(vl - 1):
                    checks.append((p + k, -1))
                checks.append((p + vl - 1, -2))
                values.append((num, p, 0, vl))
                p += vl
            elif wt == 1:
                values.append((num, p, 1, 8))
                p += 8
            elif wt == 2:
                ln, ll = varint(p)
                for k in range(ll):
                    checks.append((p + k, msg[p + k]))
                p += ll + ln
            elif wt == 5:
                p += 4
            else:
                return None
    except ValueError:
        return None
    return _Layout(checks, values)


def _read_varints(buf: U8, pos: IntArray) -> tuple[NDArray[np.uint64], IntArray]:
    """Varints at positions ``pos`` of ``buf`` (≥ 10 bytes of padding at the end)."""
    b = rows_of(buf, pos, 10)
    cont = (b & 0x80) != 0
    length = np.argmin(cont, axis=1).astype(np.int64) + 1
    vals = np.zeros(len(pos), dtype=np.uint64)
    low = (b & 0x7F).astype(np.uint64)
    for k in range(10):
        use = k < length
        if not use.any():
            break
        vals |= np.where(use, low[:, k] << np.uint64(7 * k), np.uint64(0))
    return vals, length


# =========================================================================== MCAP reading
@dataclass
class ChannelColumns:
    """Every message of one channel: times, sequence, payload views ``buf[starts:ends]``, file
    order (``file_pos``) and the channel id in its file."""

    topic: str
    schema_name: str
    log_time: IntArray
    publish_time: IntArray
    sequence: IntArray
    buf: U8
    starts: IntArray
    ends: IntArray
    file_pos: IntArray
    channel_id: int = 0

    def __len__(self) -> int:
        return len(self.log_time)

    def payload(self, i: int) -> bytes:
        return self.buf[self.starts[i]:self.ends[i]].tobytes()

    def decode(self, descriptor: Descriptor, names: Sequence[str]) -> dict[str, NDArray[Any]]:
        return ColumnCodec(descriptor).decode(self.buf, self.starts, self.ends, names)

    @classmethod
    def from_payloads(cls, topic: str, schema_name: str, log_time: IntArray, buf: U8,
                      offsets: IntArray, *, publish_time: IntArray | None = None,
                      sequence: IntArray | None = None) -> ChannelColumns:
        n = len(log_time)
        return cls(topic, schema_name, log_time,
                   log_time.copy() if publish_time is None else publish_time,
                   np.arange(1, n + 1, dtype=np.int64) if sequence is None else sequence,
                   buf, offsets[:-1].copy(), offsets[1:].copy(), np.zeros(n, dtype=np.int64))


@dataclass
class SourceChunk:
    """A chunk as stored in the source file (for verbatim copying)."""

    record: bytes | memoryview
    start: int
    end: int
    compression: str
    compressed_size: int
    uncompressed_size: int
    message_index: dict[int, bytes | memoryview]  # channel id → its message index record
    counts: dict[int, int]


@dataclass
class SourceFile:
    path: str
    channels: dict[str, ChannelColumns]
    chunks: list[SourceChunk]
    metadata: dict[str, dict[str, str]]


def _u64(b: bytes | memoryview, o: int) -> int:
    return int(struct.unpack_from("<Q", b, o)[0])


def _decompress_into(data: memoryview, compression: str, out: U8) -> None:
    """Decompress a chunk's records into ``out`` (exactly its uncompressed size)."""
    if compression == "zstd":
        import zstandard

        n = zstandard.ZstdDecompressor().stream_reader(data).readinto(
            memoryview(out))  # type: ignore[arg-type]
    else:
        raw = _decompress(data, compression, len(out))
        n = len(raw)
        out[:n] = np.frombuffer(raw, dtype=np.uint8)
    if n != len(out):
        raise ValueError(f"chunk decompressed to {n} bytes, its index says {len(out)}")


def _decompress(data: bytes | memoryview, compression: str, size: int) -> bytes:
    if compression == "":
        return bytes(data)
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame

        return bytes(lz4.frame.decompress(data))
    raise ValueError(f"unknown chunk compression {compression!r}")


def rows_of(buf: U8, starts: IntArray, width: int) -> U8:
    """``buf[starts[i] : starts[i] + width]`` for every i as an (n, width) array (a gather of
    rows of a sliding-window view: no (n, width) index array); bytes past the end read as 0."""
    n = len(starts)
    if n == 0 or width == 0:
        return np.zeros((n, width), dtype=np.uint8)
    if len(buf) < width or int(starts.max()) + width > len(buf):
        buf = np.concatenate([buf, np.zeros(width, dtype=np.uint8)])
    view = np.lib.stride_tricks.sliding_window_view(buf, width)
    return view[starts]


def gather(buf: U8, starts: IntArray, ends: IntArray) -> tuple[U8, IntArray]:
    """Concatenate ``buf[starts[i]:ends[i]]``: (bytes, offsets of length n + 1)."""
    lengths = ends - starts
    offs = np.zeros(len(starts) + 1, dtype=np.int64)
    np.cumsum(lengths, out=offs[1:])
    if int(offs[-1]) == 0:
        return np.zeros(0, dtype=np.uint8), offs
    width = int(lengths.max())
    m = rows_of(buf, starts, width)
    return m[np.arange(width)[None, :] < lengths[:, None]], offs


def read_file(path: str | Path, topics: Iterable[str] | None = None, *,
              keep_chunks: bool = False, progress: Callable[[int, int], None] | None = None
              ) -> SourceFile:
    """Every message of the chosen topics (all if None), per channel, in file order.

    Uses the summary's chunk indexes and the message indexes after each chunk; a file without
    them (unfinished, or written without indexes) is read with ``mcap``'s own reader instead.
    """
    from mcap.reader import make_reader

    wanted = None if topics is None else set(topics)
    data = Path(path).read_bytes()
    mv = memoryview(data)
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
    meta = read_metadata(path)
    if summary is None or any(not ci.message_index_offsets
                              for ci in summary.chunk_indexes if ci.chunk_length):
        return SourceFile(str(path), _read_slow(path, wanted), [], meta)
    chans = {cid: ch for cid, ch in summary.channels.items()
             if wanted is None or ch.topic in wanted}
    acc: dict[int, list[tuple[IntArray, ...]]] = {cid: [] for cid in chans}
    chunks: list[SourceChunk] = []
    cis = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    used = [any(cid in chans for cid in ci.message_index_offsets) for ci in cis]
    total = sum(ci.uncompressed_size for ci, u in zip(cis, used, strict=True) if u)
    big = np.empty(total, dtype=np.uint8)  # every needed chunk decompressed into one buffer
    base = 0
    for ci_n, ci in enumerate(cis):
        if progress is not None:
            progress(ci_n, len(cis))
        mi_recs: dict[int, bytes | memoryview] = {
            cid: mv[o:o + 9 + _u64(mv, o + 1)] for cid, o in ci.message_index_offsets.items()}
        counts = {cid: struct.unpack_from("<I", r, 11)[0] // 16 for cid, r in mi_recs.items()}
        if keep_chunks:
            chunks.append(SourceChunk(mv[ci.chunk_start_offset:ci.chunk_start_offset
                                         + ci.chunk_length], ci.message_start_time,
                                      ci.message_end_time, ci.compression, ci.compressed_size,
                                      ci.uncompressed_size, mi_recs, counts))
        if not used[ci_n]:
            continue
        o = ci.chunk_start_offset + 9 + 24 + 4
        (clen,) = struct.unpack_from("<I", mv, o)
        comp = bytes(mv[o + 4:o + 4 + clen]).decode()
        o += 4 + clen
        rlen = _u64(mv, o)
        size = ci.uncompressed_size
        chunk = big[base:base + size]
        _decompress_into(mv[o + 8:o + 8 + rlen], comp, chunk)
        for cid, rec in mi_recs.items():
            if cid not in chans:
                continue
            ent = np.frombuffer(rec, dtype="<u8", offset=15).reshape(-1, 2)
            lt = ent[:, 0].astype(np.int64)
            off = ent[:, 1].astype(np.int64)
            hdr = rows_of(chunk, off, MSG_HEADER)
            rec_len = hdr[:, 1:9].copy().view("<u8")[:, 0].astype(np.int64)
            seq = hdr[:, 11:15].copy().view("<u4")[:, 0].astype(np.int64)
            pub = hdr[:, 23:31].copy().view("<u8")[:, 0].astype(np.int64)
            st = off + MSG_HEADER + base
            en = off + 9 + rec_len + base
            fpos = (np.int64(ci_n) << np.int64(32)) | off
            acc[cid].append((lt, pub, seq, st, en, fpos))
        base += size
    out: dict[str, ChannelColumns] = {}
    for cid, ch in chans.items():
        sch = summary.schemas.get(ch.schema_id)
        parts = acc[cid]
        if parts:
            cols = [np.concatenate([p[k] for p in parts]) for k in range(6)]
            order = np.argsort(cols[5], kind="stable")
            if not np.all(order[1:] > order[:-1]):
                cols = [c[order] for c in cols]
        else:
            cols = [np.zeros(0, dtype=np.int64)] * 6
        out[ch.topic] = ChannelColumns(ch.topic, sch.name if sch else "", cols[0], cols[1],
                                       cols[2], big, cols[3], cols[4], cols[5], cid)
    return SourceFile(str(path), out, chunks, meta)


def read_columns(path: str | Path, topics: Iterable[str] | None = None,
                 progress: Callable[[int, int], None] | None = None
                 ) -> dict[str, ChannelColumns]:
    """:func:`read_file`'s channels."""
    return read_file(path, topics, progress=progress).channels


def _read_slow(path: str | Path, wanted: set[str] | None) -> dict[str, ChannelColumns]:
    from mcap.reader import make_reader

    acc: dict[str, list[tuple[int, int, int, bytes, int]]] = {}
    schemas: dict[str, str] = {}
    ids: dict[str, int] = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        for i, (schema, channel, message) in enumerate(reader.iter_messages(
                log_time_order=False)):
            if wanted is not None and channel.topic not in wanted:
                continue
            acc.setdefault(channel.topic, []).append(
                (message.log_time, message.publish_time, message.sequence, message.data, i))
            schemas[channel.topic] = schema.name if schema else ""
            ids[channel.topic] = channel.id
    out = {}
    for topic, rows in acc.items():
        datas = [r[3] for r in rows]
        offs = np.zeros(len(rows) + 1, dtype=np.int64)
        np.cumsum([len(d) for d in datas], out=offs[1:])
        out[topic] = ChannelColumns(
            topic, schemas[topic], np.array([r[0] for r in rows], dtype=np.int64),
            np.array([r[1] for r in rows], dtype=np.int64),
            np.array([r[2] for r in rows], dtype=np.int64),
            np.frombuffer(b"".join(datas), dtype=np.uint8).copy(), offs[:-1].copy(),
            offs[1:].copy(), np.array([r[4] for r in rows], dtype=np.int64), ids[topic])
    return out


def merged_order(channels: Sequence[ChannelColumns]) -> tuple[IntArray, IntArray]:
    """Log-time order over several channels, ties in file order: (channel no., row) per slot."""
    if not channels:
        z = np.zeros(0, dtype=np.int64)
        return z, z
    lt = np.concatenate([c.log_time for c in channels])
    fp = np.concatenate([c.file_pos for c in channels])
    ch = np.concatenate([np.full(len(c), i, dtype=np.int64) for i, c in enumerate(channels)])
    row = np.concatenate([np.arange(len(c), dtype=np.int64) for c in channels])
    order = np.lexsort((ch, fp, lt))
    return ch[order], row[order]


def read_metadata(path: str | Path) -> dict[str, dict[str, str]]:
    """Metadata records of a file by name (the last of a name wins)."""
    from mcap.reader import make_reader

    out: dict[str, dict[str, str]] = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        try:
            for rec in reader.iter_metadata():
                out[rec.name] = dict(rec.metadata)
        except Exception:  # noqa: BLE001 - a file without a summary has no metadata index
            return out
    return out


# =========================================================================== MCAP writing
def _s(text: str) -> bytes:
    b = text.encode()
    return struct.pack("<I", len(b)) + b


def _map_ss(d: dict[str, str]) -> bytes:
    body = b"".join(_s(k) + _s(v) for k, v in sorted(d.items()))
    return struct.pack("<I", len(body)) + body


def _record(op: int, body: bytes) -> bytes:
    return struct.pack("<BQ", op, len(body)) + body


_HDR = np.dtype([("op", "u1"), ("len", "<u8"), ("ch", "<u2"), ("seq", "<u4"), ("log", "<u8"),
                 ("pub", "<u8")])


def header_part(cid: int | IntArray, log_time: IntArray, publish_time: IntArray,
                sequence: IntArray, payload_len: IntArray) -> Part:
    """The 31-byte message record headers as a :class:`Part`."""
    n = len(log_time)
    h = np.zeros(n, dtype=_HDR)
    h["op"] = OP_MESSAGE
    h["len"] = (payload_len + 22).astype(np.uint64)
    h["ch"] = cid
    h["seq"] = (sequence & 0xFFFFFFFF).astype(np.uint32)
    h["log"] = log_time.astype(np.uint64)
    h["pub"] = publish_time.astype(np.uint64)
    return Part(h.view(np.uint8).reshape(n, MSG_HEADER), np.full(n, MSG_HEADER, np.int64))


@dataclass
class _ChunkIdx:
    start: int
    end: int
    offset: int
    length: int
    mi: dict[int, int]
    mi_len: int
    compression: str
    compressed: int
    uncompressed: int


class FastWriter:
    """Vectorised MCAP writer (chunked, indexed, summary with statistics)."""

    def __init__(self, output: str | Path | IO[bytes], *, compression: str = "zstd",
                 chunk_size: int = 1 << 20, library: str = "loadcomp") -> None:
        self._own = not hasattr(output, "write")
        self._f: IO[bytes] = (open(output, "wb") if self._own  # type: ignore[arg-type]  # noqa: SIM115
                              else output)  # type: ignore[assignment]
        self.compression = "" if compression == "none" else compression
        self.chunk_size = chunk_size
        self._pos = 0
        self._schemas: dict[str, tuple[int, bytes]] = {}
        self._channels: dict[str, tuple[int, bytes]] = {}
        self._chunks: list[_ChunkIdx] = []
        self._counts: dict[int, int] = {}
        self._meta: list[tuple[int, int, str]] = []
        self._t0: int | None = None
        self._t1: int | None = None
        self.messages = 0
        self._zc: Any = None
        self._put(MAGIC)
        self._put(_record(OP_HEADER, _s("") + _s(library)))

    def _put(self, b: bytes | memoryview) -> None:
        self._f.write(b)
        self._pos += len(b)

    def channel(self, topic: str, descriptor: Descriptor, channel_id: int | None = None) -> int:
        """Register (once) the channel of ``topic`` (id given or the next free one)."""
        if topic in self._channels:
            return self._channels[topic][0]
        name = descriptor.full_name
        if name not in self._schemas:
            sid = len(self._schemas) + 1
            data = file_descriptor_set(descriptor)
            rec = _record(OP_SCHEMA, struct.pack("<H", sid) + _s(name) + _s("protobuf")
                          + struct.pack("<I", len(data)) + data)
            self._schemas[name] = (sid, rec)
            self._put(rec)
        sid = self._schemas[name][0]
        used = {c for c, _ in self._channels.values()}
        cid = channel_id if channel_id is not None else max(used | {0}) + 1
        if cid in used:
            raise ValueError(f"channel id {cid} used twice")
        rec = _record(OP_CHANNEL, struct.pack("<HH", cid, sid) + _s(topic) + _s("protobuf")
                      + _map_ss({}))
        self._channels[topic] = (cid, rec)
        self._counts.setdefault(cid, 0)
        self._put(rec)
        return cid

    def metadata(self, name: str, data: dict[str, str]) -> None:
        rec = _record(OP_METADATA, _s(name) + _map_ss(data))
        self._meta.append((self._pos, len(rec), name))
        self._put(rec)

    def _times(self, lo: int, hi: int) -> None:
        self._t0 = lo if self._t0 is None else min(self._t0, lo)
        self._t1 = hi if self._t1 is None else max(self._t1, hi)

    def copy_chunk(self, c: SourceChunk) -> None:
        """Write a source chunk and its message indexes unchanged (channel ids must match)."""
        start = self._pos
        self._put(c.record)
        mi: dict[int, int] = {}
        mi_start = self._pos
        for cid in sorted(c.message_index):
            mi[cid] = self._pos
            self._put(c.message_index[cid])
            self._counts[cid] = self._counts.get(cid, 0) + c.counts[cid]
            self.messages += c.counts[cid]
        self._chunks.append(_ChunkIdx(c.start, c.end, start, len(c.record), mi,
                                      self._pos - mi_start, c.compression, c.compressed_size,
                                      c.uncompressed_size))
        self._times(c.start, c.end)

    def write_records(self, records: U8, rec_off: IntArray, log_time: IntArray,
                      cids: NDArray[Any]) -> None:
        """Complete message records (``records[rec_off[i]:rec_off[i+1]]``) in the order given,
        cut into chunks of about ``chunk_size`` bytes."""
        n = len(log_time)
        cuts = []
        i = 0
        while i < n:
            j = int(np.searchsorted(rec_off, rec_off[i] + self.chunk_size, side="right")) - 1
            j = min(max(j, i + 1), n)
            cuts.append((i, j))
            i = j
        raws = [records[rec_off[a]:rec_off[b]].tobytes() for a, b in cuts]
        comps = self._compress_many(raws)
        cids = np.asarray(cids)
        for (a, b), raw, comp in zip(cuts, raws, comps, strict=True):
            self._chunk(raw, comp, rec_off[a:b] - rec_off[a], log_time[a:b], cids[a:b])
        self.messages += n
        if n:
            u, c = np.unique(np.asarray(cids), return_counts=True)
            for k, v in zip(u.tolist(), c.tolist(), strict=True):
                self._counts[k] = self._counts.get(k, 0) + v
            self._times(int(log_time.min()), int(log_time.max()))

    def write_channel(self, cid: int, log_time: IntArray, publish_time: IntArray,
                      sequence: IntArray, parts: Sequence[Part]) -> None:
        """One channel's messages (payload parts), in the order given."""
        self.write_records(*channel_records(cid, log_time, publish_time, sequence, parts))

    def _compress_many(self, raws: list[bytes]) -> list[bytes]:
        """Compress chunk payloads (zstd: several at once on up to ``COMPRESS_THREADS``)."""
        if self.compression == "zstd":
            import zstandard

            if self._zc is None:
                self._zc = zstandard.ZstdCompressor(level=ZSTD_LEVEL)
            if len(raws) > 1 and COMPRESS_THREADS > 1:
                res = self._zc.multi_compress_to_buffer(raws, threads=COMPRESS_THREADS)
                return [bytes(res[k]) for k in range(len(raws))]
            return [bytes(self._zc.compress(r)) for r in raws]
        if self.compression == "lz4":
            import lz4.frame

            return [bytes(lz4.frame.compress(r)) for r in raws]
        return raws

    def _chunk(self, raw: bytes, comp: bytes, offs: IntArray, lt: IntArray,
               cids: NDArray[Any]) -> None:
        t0, t1 = int(lt.min()), int(lt.max())
        body = (struct.pack("<QQQI", t0, t1, len(raw), zlib.crc32(raw)) + _s(self.compression)
                + struct.pack("<Q", len(comp)) + comp)
        start = self._pos
        self._put(_record(OP_CHUNK, body))
        chunk_len = self._pos - start
        mi: dict[int, int] = {}
        mi_start = self._pos
        uc = np.unique(cids)
        for cid in uc.tolist():
            sel = cids == cid if len(uc) > 1 else slice(None)
            ent = np.empty((len(lt[sel]), 2), dtype="<u8")
            ent[:, 0] = lt[sel].astype(np.uint64)
            ent[:, 1] = offs[sel].astype(np.uint64)
            eb = ent.tobytes()
            mi[int(cid)] = self._pos
            self._put(_record(OP_MESSAGE_INDEX, struct.pack("<HI", int(cid), len(eb)) + eb))
        self._chunks.append(_ChunkIdx(t0, t1, start, chunk_len, mi, self._pos - mi_start,
                                      self.compression, len(comp), len(raw)))

    def finish(self) -> None:
        self._put(_record(OP_DATA_END, struct.pack("<I", 0)))
        summary_start = self._pos
        groups: list[tuple[int, int, int]] = []

        def group(op: int, recs: list[bytes]) -> None:
            if not recs:
                return
            g0 = self._pos
            for r in recs:
                self._put(r)
            groups.append((op, g0, self._pos - g0))

        group(OP_SCHEMA, [r for _, r in self._schemas.values()])
        group(OP_CHANNEL, [r for _, r in self._channels.values()])
        counts = b"".join(struct.pack("<HQ", c, n) for c, n in sorted(self._counts.items()))
        stats = struct.pack("<QHIIIIQQ", self.messages, len(self._schemas),
                            len(self._channels), 0, len(self._meta), len(self._chunks),
                            self._t0 or 0, self._t1 or 0) + struct.pack("<I", len(counts)) + counts
        group(OP_STATISTICS, [_record(OP_STATISTICS, stats)])
        cidx = []
        for c in self._chunks:
            mio = b"".join(struct.pack("<HQ", k, v) for k, v in sorted(c.mi.items()))
            cidx.append(_record(OP_CHUNK_INDEX, struct.pack("<QQQQ", c.start, c.end, c.offset,
                                                            c.length)
                                + struct.pack("<I", len(mio)) + mio
                                + struct.pack("<Q", c.mi_len) + _s(c.compression)
                                + struct.pack("<QQ", c.compressed, c.uncompressed)))
        group(OP_CHUNK_INDEX, cidx)
        group(OP_METADATA_INDEX, [_record(OP_METADATA_INDEX, struct.pack("<QQ", o, ln) + _s(nm))
                                  for o, ln, nm in self._meta])
        offset_start = self._pos
        for op, g0, gl in groups:
            self._put(_record(OP_SUMMARY_OFFSET, struct.pack("<BQQ", op, g0, gl)))
        self._put(_record(OP_FOOTER, struct.pack("<QQI", summary_start, offset_start, 0)))
        self._put(MAGIC)
        self._f.flush()
        if self._own:
            self._f.close()


def channel_records(cid: int, log_time: IntArray, publish_time: IntArray, sequence: IntArray,
                    parts: Sequence[Part]) -> tuple[U8, IntArray, IntArray, IntArray]:
    """Message records of one channel (for :meth:`FastWriter.write_records`); no writer state,
    so it can run in another thread while the writer compresses and writes."""
    n = len(log_time)
    plen = np.zeros(n, dtype=np.int64)
    for p in parts:
        plen += p.length
    recs, offs = assemble([header_part(cid, log_time, publish_time, sequence, plen), *parts])
    return recs, offs, log_time, np.full(n, cid, dtype=np.int64)


def raw_records(chans: Sequence[ChannelColumns]) -> tuple[U8, IntArray, IntArray, IntArray]:
    """Message records of several channels merged in log-time order (ties in file order):
    (bytes, offsets, log times, channel ids), each channel written under its own id."""
    order_ch, order_row = merged_order(chans)
    n = len(order_ch)
    lt = np.empty(n, dtype=np.int64)
    pub = np.empty(n, dtype=np.int64)
    seq = np.empty(n, dtype=np.int64)
    cid = np.empty(n, dtype=np.int64)
    st = np.empty(n, dtype=np.int64)
    en = np.empty(n, dtype=np.int64)
    buf_id = np.empty(n, dtype=np.int64)
    bufs: list[U8] = []
    for i, c in enumerate(chans):
        sel = order_ch == i
        r = order_row[sel]
        lt[sel], pub[sel], seq[sel] = c.log_time[r], c.publish_time[r], c.sequence[r]
        cid[sel] = c.channel_id
        k = next((j for j, b in enumerate(bufs) if b is c.buf), None)
        if k is None:
            bufs.append(c.buf)
            k = len(bufs) - 1
        st[sel], en[sel], buf_id[sel] = c.starts[r], c.ends[r], k
    if len(bufs) > 1:
        base = np.cumsum([0] + [len(b) for b in bufs])
        big = np.concatenate(bufs)
        st = st + base[buf_id]
        en = en + base[buf_id]
    else:
        big = bufs[0] if bufs else np.zeros(0, dtype=np.uint8)
    payload, poffs = gather(big, st, en)
    plen = np.diff(poffs)
    hdr = header_part(cid, lt, pub, seq, plen)
    width = int(plen.max()) if n else 0
    pm = np.zeros((n, width), dtype=np.uint8)
    pm[np.arange(width)[None, :] < plen[:, None]] = payload
    recs, offs = assemble([hdr, Part(pm, plen)])
    return recs, offs, lt, cid


# =========================================================================== replay
@dataclass
class ReplayResult:
    """What a replay did (for the CLI and the bench)."""

    source: str
    output: str
    engine: str
    estimators: list[str]
    samples: dict[str, int]
    duration_s: float
    late_forces: int
    peaks: dict[str, list[Any]] = field(default_factory=dict)
    reasons: list[str] = field(default_factory=list)
    stages_s: dict[str, float] = field(default_factory=dict)


def is_derived(topic: str) -> bool:
    rel = topic.split("/", 1)[-1]
    return any(rel.startswith(p) for p in DERIVED)


def replay(source: str | Path, output: str | Path, *, estimators: Sequence[Any] | None = None,
           engine: str = "auto", settings: Any = None, compression: str = "zstd",
           progress: Callable[[str, float], None] | None = None,
           clock: Callable[[], float] | None = None, jobs: int = 2) -> ReplayResult:
    """Replay ``source`` into ``output`` (module docstring).

    ``estimators``: EstimatorConfig list (default: those of the recording's configuration);
    ``settings``: a NodeSettings to use instead of the recording's; ``engine``: ``auto`` (the
    vectorised engine unless a wait bound was hit in the recording), ``batch`` or ``stream``.
    ``clock``: only to time the stages for ``loadcomp bench replay`` (never used for results);
    ``jobs``: processes for the estimators of long recordings.
    """
    from loadcomp.analysis import simulate as offline
    from loadcomp.processing.node import run_batch

    stages: dict[str, float] = {}
    last = [clock() if clock else 0.0]

    def tick(stage: str, frac: float) -> None:
        if progress is not None:
            progress(stage, frac)

    def lap(name: str) -> None:
        if clock is not None:
            now = clock()
            stages[name] = now - last[0]
            last[0] = now

    tick("reading", 0.0)
    src = read_file(source, keep_chunks=True,
                    progress=lambda i, n: tick("reading", i / max(n, 1)))
    chans = src.channels
    st = settings if settings is not None else offline.settings_from_metadata(src.metadata)
    if estimators is not None:
        st = st.with_estimators(estimators)
    inp = offline.input_streams(chans)
    lap("read_decode")
    reasons: list[str] = []
    causal = all(st.bank(live=False).causal(e.label) for e in st.estimators)
    used = "stream" if engine == "stream" else "batch"
    res = None
    if engine in ("auto", "batch"):
        tick("processing", 0.0)
        res = run_batch(inp, st, jobs=jobs)
        reasons = res.reasons
        if engine == "auto" and res.needs_stream and causal:
            used = "stream"
    if used == "stream":
        tick("processing (streaming)", 0.0)
        outputs = offline.stream_outputs(chans, st, progress=lambda f: tick("processing", f))
    else:
        assert res is not None
        outputs = offline.batch_outputs(res, inp, chans)
    lap("process")
    tick("writing", 0.0)
    doc = {"source": str(source), "engine": used,
           "estimators": [e.describe() for e in st.estimators], "settings": st.describe(),
           "reasons": reasons}
    meta = {k: v for k, v in src.metadata.items() if k not in ("replay", "node")}
    meta["replay"] = {"json": json.dumps(doc, sort_keys=True)}
    meta["node"] = {"json": json.dumps(st.describe(), sort_keys=True)}
    offline.write_recording(output, src, outputs, metadata=meta, compression=compression,
                            progress=lambda f: tick("writing", f))
    lap("write")
    n_w = len(inp.wrench)
    dur = 0.0
    if n_w > 1:
        dur = (int(inp.wrench.recv_time_ns[-1]) - int(inp.wrench.recv_time_ns[0])) / 1e9
    late = sum(outputs.late_forces.values())
    return ReplayResult(str(source), str(output), used, [e.label for e in st.estimators],
                        {"poses": len(inp.pose), "wrenches": n_w}, dur, late, outputs.peaks,
                        reasons, stages)


def decode_channel(ch: ChannelColumns) -> list[Message]:
    """Decode every message of a channel with protobuf (small channels)."""
    cls = message_class(ch.topic)
    if cls is None:
        return []
    out = []
    for i in range(len(ch)):
        m = cls()
        m.ParseFromString(ch.payload(i))
        out.append(m)
    return out


__all__ = [
    "ChannelColumns",
    "ColumnCodec",
    "FastWriter",
    "Part",
    "ReplayResult",
    "SourceChunk",
    "SourceFile",
    "assemble",
    "channel_records",
    "decode_channel",
    "gather",
    "header_part",
    "is_derived",
    "merged_order",
    "raw_records",
    "read_columns",
    "read_file",
    "read_metadata",
    "replay",
]
