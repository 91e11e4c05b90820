"""``loadcomp recover``: rewrite what survived of an MCAP file into a valid, finished file.

A recorder killed by SIGKILL or a power loss leaves a file without summary and footer whose last
chunk may be cut; ``make_reader`` refuses it. This module walks the file record by record from the
start (each record is ``opcode:u8, length:u64, content``), keeps every complete record,
decompresses and CRC-checks every chunk, and writes schemas, channels, messages (times, sequence
numbers and payload bytes unchanged), metadata and attachments into a new file with chunks,
indexes and a summary.

What cannot be kept is reported, not hidden:
  - the cut: the offset where the file ends inside a record, which record it was and how many of
    its bytes are missing (an unfinished chunk: its messages are lost; nobody can count them);
  - chunks whose data fails to decompress or fails its CRC (skipped; the walk goes on after them,
    since a chunk's length is known from its header), with their time range;
  - messages whose channel was defined only in a lost chunk.

The source is never modified; the output is written to ``<out>.partial`` and renamed when complete.
"""

from __future__ import annotations

import io
import os
import struct
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    Header,
    Message,
    Metadata,
    Schema,
)
from mcap.stream_reader import breakup_chunk
from mcap.writer import CompressionType, IndexType, Writer

MAGIC = b"\x89MCAP0\r\n"
_RECORD_HEAD = struct.Struct("<BQ")
_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "": CompressionType.NONE,
                "none": CompressionType.NONE}
_OPCODE_NAMES = {int(v): k.lower() for k, v in Opcode.__members__.items()}
_INDEX_RECORDS = ("message_index", "chunk_index", "attachment_index", "metadata_index",
                  "statistics", "summary_offset", "data_end", "footer")


class RecoverError(Exception):
    """The input cannot be recovered at all (not MCAP, empty, unreadable); nothing was written."""


@dataclass
class LostChunk:
    offset: int
    reason: str
    start_ns: int | None = None
    end_ns: int | None = None


@dataclass
class RecoverReport:
    """What :func:`recover` kept and what it could not (byte offsets into the source file)."""

    source: Path
    output: Path
    size_bytes: int
    library: str = ""
    complete: bool = False  # the source had its footer: nothing was lost
    data_end: bool = False  # the data section ended properly (DataEnd record)
    good_until: int = 0  # end offset of the last complete record
    cut_record: str | None = None  # the record the file ends in, if any
    cut_missing_bytes: int = 0
    messages: int = 0
    per_topic: Counter[str] = field(default_factory=Counter)
    chunks: int = 0
    lost_chunks: list[LostChunk] = field(default_factory=list)
    orphan_messages: int = 0  # channel unknown (defined in a lost chunk)
    metadata: int = 0
    attachments: int = 0
    first_ns: int | None = None
    last_ns: int | None = None

    @property
    def lost_bytes(self) -> int:
        """Bytes of the source not rewritten: the cut tail (after the data section: the old
        summary, rebuilt anyway, is not counted)."""
        return 0 if self.data_end else self.size_bytes - self.good_until

    @property
    def cut_holds_data(self) -> bool:
        """The cut record held data (a chunk, message, …), not just an index the writer rebuilds."""
        return self.lost_bytes > 0 and self.cut_record not in _INDEX_RECORDS

    @property
    def anything_lost(self) -> bool:
        """Data is known or likely lost: a cut data record, bad chunks, orphans, or a file that
        stops without its data end (the writer's unflushed chunk never reached the disk)."""
        return bool(self.cut_holds_data or self.lost_chunks or self.orphan_messages
                    or not self.data_end)

    def lines(self) -> list[str]:
        """The report: what was kept (per topic, right under "kept"), then what was lost."""
        out = [
            f"{self.source} → {self.output}",
            f"kept: {self.messages} messages in {len(self.per_topic)} topics "
            f"({self.chunks} chunks), {self.metadata} metadata, {self.attachments} attachments",
            *(f"  kept {topic}: {n}" for topic, n in sorted(self.per_topic.items())),
        ]
        if self.first_ns is not None and self.last_ns is not None:
            out.append(
                f"log time: {self.first_ns / 1e9:.6f} … {self.last_ns / 1e9:.6f} "
                f"({(self.last_ns - self.first_ns) / 1e9:.3f} s)"
            )
        if self.complete and not self.anything_lost:
            out.append("lost: nothing (the source was a finished file)")
            return out
        if self.data_end and not self.anything_lost:
            out.append("lost: nothing (data section complete; summary rebuilt)")
        elif not self.lost_bytes and not self.data_end:
            last = f"{self.last_ns / 1e9:.6f}" if self.last_ns is not None else "-"
            out.append(
                "lost: what the writer still held when it stopped (the file ends between records, "
                f"without its data end; nothing after log time {last} reached the disk)"
            )
        if self.lost_bytes and not self.cut_holds_data:
            out.append(f"lost: nothing with data (the file ends in an unfinished {self.cut_record} "
                       "record; indexes are rebuilt)")
        elif self.lost_bytes:
            what = (f"an unfinished {self.cut_record} record, {self.cut_missing_bytes} bytes short"
                    if self.cut_record else "a cut record header")
            after = f" after log time {self.last_ns / 1e9:.6f}" if self.last_ns is not None else ""
            out.append(
                f"lost: the last {self.lost_bytes} bytes from offset {self.good_until}: {what}"
                f" (whatever it held{after} is gone)"
            )
        for lc in self.lost_chunks:
            span = (f", log time {lc.start_ns / 1e9:.6f} … {lc.end_ns / 1e9:.6f}"
                    if lc.start_ns is not None and lc.end_ns is not None else "")
            out.append(f"lost: chunk at offset {lc.offset}: {lc.reason}{span}")
        if self.orphan_messages:
            out.append(f"lost: {self.orphan_messages} messages whose channel was in a lost chunk")
        return out

    def to_dict(self) -> dict[str, object]:
        return {
            "source": str(self.source), "output": str(self.output), "size_bytes": self.size_bytes,
            "complete": self.complete, "messages": self.messages,
            "per_topic": dict(sorted(self.per_topic.items())), "chunks": self.chunks,
            "lost_bytes": self.lost_bytes, "cut_record": self.cut_record,
            "anything_lost": self.anything_lost,
            "cut_missing_bytes": self.cut_missing_bytes,
            "lost_chunks": [lc.__dict__ for lc in self.lost_chunks],
            "orphan_messages": self.orphan_messages, "first_ns": self.first_ns,
            "last_ns": self.last_ns,
        }


def default_output(source: Path) -> Path:
    """``run.mcap`` → ``run.recovered.mcap``."""
    return source.with_name(f"{source.stem}.recovered.mcap")


class _Copier:
    """Re-registers schemas and channels (ids remapped) and copies messages into a new writer."""

    def __init__(self, writer: Writer, report: RecoverReport) -> None:
        self.w = writer
        self.report = report
        self.schemas: dict[int, int] = {0: 0}
        self.channels: dict[int, tuple[int, str]] = {}

    def schema(self, s: Schema) -> None:
        if s.id not in self.schemas:
            self.schemas[s.id] = self.w.register_schema(name=s.name, encoding=s.encoding,
                                                        data=s.data)

    def channel(self, c: Channel) -> None:
        if c.id in self.channels:
            return
        sid = self.schemas.get(c.schema_id)
        if sid is None:  # its schema was lost: keep the channel, schemaless
            sid = 0
        cid = self.w.register_channel(topic=c.topic, message_encoding=c.message_encoding,
                                      schema_id=sid, metadata=dict(c.metadata))
        self.channels[c.id] = (cid, c.topic)

    def message(self, m: Message) -> None:
        ch = self.channels.get(m.channel_id)
        if ch is None:
            self.report.orphan_messages += 1
            return
        self.w.add_message(channel_id=ch[0], log_time=m.log_time, data=m.data,
                           publish_time=m.publish_time, sequence=m.sequence)
        r = self.report
        r.messages += 1
        r.per_topic[ch[1]] += 1
        r.first_ns = m.log_time if r.first_ns is None else min(r.first_ns, m.log_time)
        r.last_ns = m.log_time if r.last_ns is None else max(r.last_ns, m.log_time)

    def records(self, records: Iterable[object]) -> None:
        for rec in records:
            if isinstance(rec, Schema):
                self.schema(rec)
            elif isinstance(rec, Channel):
                self.channel(rec)
            elif isinstance(rec, Message):
                self.message(rec)


def _parse(content: bytes, cls: type[Chunk | Header | Schema | Channel | Metadata | Attachment]
           ) -> object:
    return cls.read(ReadDataStream(io.BytesIO(content)))


def _walk(f: IO[bytes], size: int, copier: _Copier, report: RecoverReport) -> None:
    pos = len(MAGIC)
    while True:
        head = f.read(_RECORD_HEAD.size)
        if len(head) == 0:
            return  # ends cleanly between records, but without a footer
        if len(head) < _RECORD_HEAD.size:
            report.cut_record = None
            return
        opcode, length = _RECORD_HEAD.unpack(head)
        name = _OPCODE_NAMES.get(opcode, f"unknown(0x{opcode:02x})")
        if pos + _RECORD_HEAD.size + length > size:
            report.cut_record = name
            report.cut_missing_bytes = pos + _RECORD_HEAD.size + length - size
            return
        content = f.read(length)
        end = pos + _RECORD_HEAD.size + length
        if opcode == Opcode.FOOTER:
            report.good_until = end
            report.complete = True
            return
        if opcode == Opcode.DATA_END:
            report.good_until = end
            report.data_end = True
            f.seek(size - len(MAGIC))
            report.complete = f.read(len(MAGIC)) == MAGIC  # summary, footer and magic follow
            return  # the summary is rebuilt by the writer
        try:
            if opcode == Opcode.CHUNK:
                chunk = _parse(content, Chunk)
                assert isinstance(chunk, Chunk)
                try:
                    copier.records(breakup_chunk(chunk, validate_crc=True))
                    report.chunks += 1
                except Exception as err:  # noqa: BLE001 - corrupt data: skip this chunk only
                    report.lost_chunks.append(LostChunk(
                        pos, f"{type(err).__name__}: {err}", chunk.message_start_time,
                        chunk.message_end_time,
                    ))
            elif opcode == Opcode.HEADER:
                h = _parse(content, Header)
                assert isinstance(h, Header)
                report.library = h.library
            elif opcode == Opcode.SCHEMA:
                s = _parse(content, Schema)
                assert isinstance(s, Schema)
                copier.schema(s)
            elif opcode == Opcode.CHANNEL:
                c = _parse(content, Channel)
                assert isinstance(c, Channel)
                copier.channel(c)
            elif opcode == Opcode.MESSAGE:
                copier.message(Message.read(ReadDataStream(io.BytesIO(content)), length))
            elif opcode == Opcode.METADATA:
                md = _parse(content, Metadata)
                assert isinstance(md, Metadata)
                copier.w.add_metadata(name=md.name, data=dict(md.metadata))
                report.metadata += 1
            elif opcode == Opcode.ATTACHMENT:
                at = _parse(content, Attachment)
                assert isinstance(at, Attachment)
                copier.w.add_attachment(create_time=at.create_time, log_time=at.log_time,
                                        name=at.name, media_type=at.media_type, data=at.data)
                report.attachments += 1
            # message indexes, chunk indexes, statistics …: rebuilt by the writer
        except (McapError, struct.error, UnicodeDecodeError, ValueError) as err:
            report.lost_chunks.append(LostChunk(pos, f"unreadable {name} record: {err}"))
        report.good_until = end
        pos = end


def recover(
    source: str | Path, output: str | Path | None = None, *, force: bool = False,
    compression: str | None = None, chunk_size: int = 1 << 20,
) -> RecoverReport:
    """Rewrite every complete record of ``source`` into ``output`` (default
    ``<stem>.recovered.mcap``); ``compression`` defaults to that of the source's first chunk."""
    src = Path(source)
    out = Path(output) if output is not None else default_output(src)
    if out.resolve() == src.resolve():
        raise RecoverError(f"{out}: the output must not be the file being recovered")
    if out.exists() and not force:
        raise RecoverError(f"{out} exists; pass --force to overwrite it or choose --out")
    try:
        size = src.stat().st_size
        f = open(src, "rb")  # noqa: SIM115 - closed below
    except OSError as err:
        raise RecoverError(f"{src}: {err.strerror or err}") from None
    with f:
        if size == 0:
            raise RecoverError(f"{src}: empty file (0 bytes): nothing to recover")
        magic = f.read(len(MAGIC))
        if magic != MAGIC[: len(magic)]:
            raise RecoverError(f"{src}: not an MCAP file (bad magic {magic[:8]!r})")
        if len(magic) < len(MAGIC):
            raise RecoverError(f"{src}: only {size} bytes, cut inside the MCAP magic")
        comp = compression if compression is not None else _first_chunk_compression(f, size)
        f.seek(len(MAGIC))
        report = RecoverReport(src, out, size, good_until=len(MAGIC))
        partial = out.with_name(out.name + ".partial")
        partial.parent.mkdir(parents=True, exist_ok=True)
        with open(partial, "wb") as g:
            # no summary offsets: mcap's writer points them at empty groups too (no attachment
            # or metadata index), which the spec does not allow; they are optional
            writer = Writer(g, chunk_size=chunk_size, compression=_COMPRESSION[comp],
                            index_types=IndexType.ALL, use_chunking=True, use_statistics=True,
                            use_summary_offsets=False)
            profile, library = _header(src)
            writer.start(profile=profile, library=library or "loadcomp-recover")
            try:
                _walk(f, size, _Copier(writer, report), report)
            finally:
                writer.finish()
        os.replace(partial, out)
    return report


def _header(src: Path) -> tuple[str, str]:
    with open(src, "rb") as f:
        f.seek(len(MAGIC))
        head = f.read(_RECORD_HEAD.size)
        if len(head) == _RECORD_HEAD.size:
            opcode, length = _RECORD_HEAD.unpack(head)
            if opcode == Opcode.HEADER and length < 1 << 20:
                try:
                    h = _parse(f.read(length), Header)
                    assert isinstance(h, Header)
                    return h.profile, h.library
                except Exception:  # noqa: BLE001 - a cut header: default names
                    pass
    return "", ""


def _first_chunk_compression(f: IO[bytes], size: int) -> str:
    """Compression of the first complete chunk ("zstd" when there is none)."""
    pos = len(MAGIC)
    f.seek(pos)
    while pos + _RECORD_HEAD.size <= size:
        opcode, length = _RECORD_HEAD.unpack(f.read(_RECORD_HEAD.size))
        if pos + _RECORD_HEAD.size + length > size:
            break
        if opcode == Opcode.CHUNK:
            fixed = f.read(8 + 8 + 8 + 4 + 4)
            (n,) = struct.unpack("<I", fixed[-4:])
            name = f.read(n).decode("utf-8", "replace")
            return name if name in _COMPRESSION else "zstd"
        f.seek(length, io.SEEK_CUR)
        pos += _RECORD_HEAD.size + length
    return "zstd"
