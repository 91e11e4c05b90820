"""MCAP recordings: protobuf channels with complete FileDescriptorSets, explicit times.

- One schema per message type (name = full protobuf name, data = serialized FileDescriptorSet with
  the file and all its imports), one channel per topic, ``message_encoding = "protobuf"``: Foxglove
  and any third-party reader can decode every message from the file alone.
- Written with foxglove-sdk's compiled MCAP writer (:class:`RecordingWriter`); read with the
  ``mcap`` library.
- Times (the MCAP spec: ``log_time`` when the message was recorded, ``publish_time`` when it was
  published, equal when not known apart): ``log_time = publish_time =`` the host receive time the
  message carries (``recv_time_ns``: when the ingest received the datagram and published it;
  derived messages carry the time of the sample they were computed from). So every time in a file
  comes from the messages themselves: a replay writes the same times however fast it runs. When
  the recorder itself got a message is not kept.
"""

from __future__ import annotations

import errno
import os
from collections import defaultdict
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, Self

import foxglove
from foxglove.mcap import MCAPCompression, MCAPWriteOptions
from google.protobuf import descriptor_pb2
from google.protobuf.descriptor import Descriptor, FileDescriptor
from google.protobuf.message import Message
from mcap.reader import make_reader

from loadcomp.runtime.topics import message_class


def file_descriptor_set(descriptor: Descriptor) -> bytes:
    """Serialized FileDescriptorSet of the message's file and everything it imports."""
    fds = descriptor_pb2.FileDescriptorSet()
    seen: set[str] = set()

    def add(fd: FileDescriptor) -> None:
        if fd.name in seen:
            return
        seen.add(fd.name)
        for dep in fd.dependencies:
            add(dep)
        proto = descriptor_pb2.FileDescriptorProto()
        fd.CopyToProto(proto)
        fds.file.append(proto)

    add(descriptor.file)
    return fds.SerializeToString()


_COMPRESSION = {"zstd": MCAPCompression.Zstd, "lz4": MCAPCompression.Lz4, "none": None}


class _Sink:
    """The file under the writer. It remembers the first write error (the SDK reports it only on
    the next flush), so the next message fails at once with the OSError itself; after an error
    it reports the position of the last complete write (the SDK checks its bookkeeping)."""

    def __init__(self, f: IO[bytes]) -> None:
        self.f = f
        self.error: OSError | None = None
        self._pos = 0

    def write(self, data: bytes | bytearray) -> int:
        if self.error is not None:
            raise self.error
        try:
            n = self.f.write(data)
        except OSError as err:
            self.error = err
            raise
        self._pos += len(data)
        return len(data) if n is None else n

    def seek(self, offset: int, whence: int = 0) -> int:
        if self.error is not None:
            return self._pos
        try:  # a buffered file writes out its buffer first: the write error may come here
            self._pos = self.f.seek(offset, whence)
        except OSError as err:
            self.error = err
            raise
        return self._pos

    def flush(self) -> None:
        if self.error is not None:
            raise self.error
        try:
            self.f.flush()
        except OSError as err:
            self.error = err
            raise


def _is_panic(err: BaseException) -> bool:
    """A Rust panic inside the SDK (pyo3's PanicException, a BaseException)."""
    return type(err).__name__ == "PanicException"


class FinishOnExit:
    """``with`` a writer: finished when the block ends, abandoned when it raises."""

    def finish(self) -> None:
        raise NotImplementedError

    def abandon(self) -> None:
        raise NotImplementedError

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        if exc[0] is None:
            self.finish()
        else:
            self.abandon()


class RecordingWriter(FinishOnExit):
    """Writes protobuf messages to one MCAP file; not thread-safe (one writer thread).

    ``write_raw``/``checkpoint``/``finish`` raise OSError (e.g. ENOSPC) like any file write.
    """

    def __init__(
        self,
        output: str | Path | IO[bytes],
        *,
        compression: str = "zstd",
        chunk_size: int = 1 << 20,
    ) -> None:
        self._own = isinstance(output, (str, Path))
        self._stream: IO[bytes] = (
            open(output, "wb") if isinstance(output, (str, Path)) else output  # noqa: SIM115
        )
        self._sink = _Sink(self._stream)
        self._ctx = foxglove.Context()
        opts = MCAPWriteOptions(compression=_COMPRESSION[compression], chunk_size=chunk_size,
                                compression_threads=0, profile="")
        self.finished = False
        self._writer: Any = None
        try:
            self._writer = foxglove.open_mcap(self._sink, context=self._ctx,
                                              writer_options=opts)
        except BaseException as err:
            if not isinstance(err, RuntimeError) and not _is_panic(err):
                raise
            self.finished = True
            if self._own:
                self._stream.close()
            raise self._sink.error or OSError(errno.EIO, str(err)) from err
        self._schemas: dict[str, foxglove.Schema] = {}
        self._channels: dict[str, Any] = {}
        self.messages = 0

    def _channel(self, topic: str, descriptor: Descriptor) -> Any:
        ch = self._channels.get(topic)
        if ch is None:
            name = descriptor.full_name
            sch = self._schemas.get(name)
            if sch is None:
                sch = foxglove.Schema(name=name, encoding="protobuf",
                                      data=file_descriptor_set(descriptor))
                self._schemas[name] = sch
            ch = foxglove.Channel(topic, message_encoding="protobuf", schema=sch,
                                  context=self._ctx)
            self._channels[topic] = ch
        return ch

    def write_raw(self, topic: str, descriptor: Descriptor, payload: bytes, log_time: int) -> None:
        """Write already-serialized bytes of ``descriptor``'s type at ``log_time`` (ns)."""
        if self._sink.error is not None:
            raise self._sink.error
        self._channel(topic, descriptor).log(payload, log_time=log_time)
        self.messages += 1

    def write(self, topic: str, msg: Message, log_time: int) -> None:
        self.write_raw(topic, msg.DESCRIPTOR, msg.SerializeToString(), log_time)

    def write_many(self, topics: Sequence[str], which: Sequence[int], log_times: Sequence[int],
                   payloads: Iterable[bytes]) -> None:
        """Many messages in the order given: message i is ``payloads[i]`` on
        ``topics[which[i]]`` at ``log_times[i]`` (ns); every topic must have a known type."""
        if self._sink.error is not None:
            raise self._sink.error
        logs = []
        for topic in topics:
            cls = message_class(topic)
            if cls is None:
                raise ValueError(f"{topic}: no message type is known for this topic")
            logs.append(self._channel(topic, cls.DESCRIPTOR).base.log)
        n = 0
        for k, lt, data in zip(which, log_times, payloads, strict=True):
            logs[k](data, lt, None)
            n += 1
        self.messages += n

    def metadata(self, name: str, data: dict[str, str]) -> None:
        self._call(self._writer.write_metadata, name, data)

    def attachment(self, name: str, data: bytes, log_time: int, media_type: str) -> None:
        self._call(self._writer.attach, log_time=log_time, create_time=log_time, name=name,
                   media_type=media_type, data=data)

    def _call(self, fn: Any, *args: Any, **kwargs: Any) -> None:
        """An SDK call; its failure after a write error is that error (OSError)."""
        try:
            fn(*args, **kwargs)
        except BaseException as err:
            if not isinstance(err, RuntimeError) and not _is_panic(err):
                raise
            if self._sink.error is not None:
                raise self._sink.error from err
            raise OSError(errno.EIO, str(err)) from err

    def checkpoint(self, *, fsync: bool = True) -> None:
        """Close the open chunk (if it holds messages), write it out and, with ``fsync``, force it
        to the disk: after this, a SIGKILL or power loss loses nothing written so far (``loadcomp
        recover`` gets it back). Raises OSError (e.g. ENOSPC) like any write."""
        self._call(self._writer.flush)
        if fsync:
            try:
                os.fsync(self._stream.fileno())
            except OSError as err:
                if err.errno not in (errno.EINVAL, errno.ENOTSUP):  # pipes, character devices
                    raise
            except (AttributeError, ValueError):  # in-memory streams have no descriptor
                pass

    def abandon(self) -> None:
        """Stop using a file that failed (disk full, I/O error) without finishing it; never raises.
        What reached the disk stays readable with ``loadcomp recover``."""
        if self.finished:
            return
        self.finished = True
        if self._sink.error is None:
            self._sink.error = OSError(errno.EIO, "the file was abandoned")
        try:
            self._writer.close()
        except BaseException as err:  # the writer refuses after the error: expected
            if not isinstance(err, Exception) and not _is_panic(err):
                raise
        if self._own:
            try:
                self._stream.close()
            except OSError:
                pass

    def finish(self) -> None:
        if self.finished:
            return
        self._call(self._writer.close)
        self.finished = True
        if self._own:
            self._stream.close()

def log_time_of(msg: Message, fallback_ns: int) -> int:
    """MCAP ``log_time`` of a message, ns: its ``recv_time_ns``; for ``foxglove.Log`` its
    ``timestamp``; ``fallback_ns`` for a message that carries neither."""
    fields = msg.DESCRIPTOR.fields_by_name
    if "recv_time_ns" in fields:
        return int(msg.recv_time_ns)  # type: ignore[attr-defined]
    if "timestamp" in fields and msg.HasField("timestamp"):
        ts = msg.timestamp  # type: ignore[attr-defined]
        return int(ts.seconds) * 1_000_000_000 + int(ts.nanos)
    return fallback_ns


@dataclass(frozen=True, slots=True)
class RecordedMessage:
    topic: str
    log_time: int
    publish_time: int
    message: Any  # the decoded protobuf message


def iter_messages(path: str | Path, topics: list[str] | None = None) -> Iterator[RecordedMessage]:
    """Decode every message of a loadcomp recording (log-time order, ties in file order)."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        for _schema, channel, message in reader.iter_messages(topics=topics):
            cls = message_class(channel.topic)
            if cls is None:
                continue
            m = cls()
            m.ParseFromString(message.data)
            yield RecordedMessage(channel.topic, message.log_time, message.publish_time, m)


RATE_MIN_MESSAGES = 10
RATE_MIN_SPAN_S = 1.0
"""A channel's mean rate is given only over at least this many messages and seconds: 3 messages
of a burst (or one event a minute) have no rate worth printing."""


@dataclass
class ChannelInfo:
    topic: str
    schema: str
    encoding: str
    count: int
    first_ns: int | None = None  # log times of its first and last message, ns
    last_ns: int | None = None

    @property
    def span_s(self) -> float:
        """Log time from the first message to the last, s."""
        if self.first_ns is None or self.last_ns is None:
            return 0.0
        return max(0, self.last_ns - self.first_ns) / 1e9

    @property
    def rate_hz(self) -> float | None:
        """Mean message rate over the channel's span, Hz; None when it would mean nothing
        (:data:`RATE_MIN_MESSAGES`, :data:`RATE_MIN_SPAN_S`; :attr:`rate_note` says why)."""
        if self.count < RATE_MIN_MESSAGES or self.span_s < RATE_MIN_SPAN_S:
            return None
        return (self.count - 1) / self.span_s

    @property
    def rate_note(self) -> str:
        """Why there is no rate ("" when there is one)."""
        if self.rate_hz is not None:
            return ""
        span = self.span_s
        took = f"{span * 1e3:.3g} ms" if span < 1 else f"{span:.3g} s"
        return (f"{self.count} message{'s' * (self.count != 1)} in {took}: no rate under "
                f"{RATE_MIN_MESSAGES} messages or {RATE_MIN_SPAN_S:g} s")


@dataclass
class FileInfo:
    path: str
    library: str
    messages: int
    start_ns: int
    end_ns: int
    channels: list[ChannelInfo] = field(default_factory=list)
    compression: dict[str, int] = field(default_factory=dict)
    chunks: int = 0
    metadata: list[str] = field(default_factory=list)
    attachments: list[str] = field(default_factory=list)

    @property
    def duration_s(self) -> float:
        return max(0, self.end_ns - self.start_ns) / 1e9


def file_info(path: str | Path) -> FileInfo:
    """Summary of an MCAP file, like ``mcap info`` (per-channel times from the messages)."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        if summary is None:
            raise ValueError(
                f"{path}: no summary section (unfinished file? try `loadcomp recover`)"
            )
        stats = summary.statistics
        channels: dict[int, ChannelInfo] = {}
        for cid, ch in summary.channels.items():
            sch = summary.schemas.get(ch.schema_id)
            channels[cid] = ChannelInfo(
                topic=ch.topic,
                schema=sch.name if sch else "",
                encoding=ch.message_encoding,
                count=stats.channel_message_counts.get(cid, 0) if stats else 0,
            )
        for _s, ch, msg in reader.iter_messages(log_time_order=False):
            ci = channels[ch.id]
            if ci.first_ns is None or msg.log_time < ci.first_ns:
                ci.first_ns = msg.log_time
            if ci.last_ns is None or msg.log_time > ci.last_ns:
                ci.last_ns = msg.log_time
        compression: dict[str, int] = defaultdict(int)
        for idx in summary.chunk_indexes:
            compression[idx.compression or "none"] += 1
        return FileInfo(
            path=str(path),
            library=header.library,
            messages=stats.message_count if stats else 0,
            start_ns=stats.message_start_time if stats else 0,
            end_ns=stats.message_end_time if stats else 0,
            channels=sorted(channels.values(), key=lambda c: c.topic),
            compression=dict(compression),
            chunks=len(summary.chunk_indexes),
            metadata=[m.name for m in summary.metadata_indexes],
            attachments=[a.name for a in summary.attachment_indexes],
        )
