"""A session's recording, window by window, and written in a second process for a replay (or a
simulation) whose own process computes.

:class:`SessionWriter`: raw messages and the node's outputs of a window into one recording in log
order (:func:`write_window`: the one place that orders them and encodes the node's outputs, one
protobuf message per sample).

foxglove-sdk's writer costs about 1.5 µs a message, and a replay with four estimators writes
about 7500 messages per second of cell, each of them encoded first, so in one process writing
is about half of a replay's time. :class:`WriterProcess` takes the same calls (``metadata``,
``write_many``, and ``write_window``: a window's raw messages and the node's outputs, as numpy
columns, encoded there) and pickles them to ``python -m loadcomp.recording.writing OUTPUT
COMPRESSION``. That process makes them, in the same order, on one ``RecordingWriter``: the same
calls in the same order give the same bytes as in one process.

Errors: one the writing process met (a full disk, a path it cannot open) comes back as it was
raised there, at :meth:`WriterProcess.finish` or at the next call after that process stopped.
Leaving the ``with`` block on an exception abandons the file, as ``RecordingWriter`` does.
"""

from __future__ import annotations

import pickle
import subprocess
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

from loadcomp.recording.mcapio import FinishOnExit, RecordingWriter
from loadcomp.recording.stored import RawColumns, raw_columns, widen_pipe

if TYPE_CHECKING:  # the writing process starts with the writer alone (it overlaps the caller's
    # set-up); numpy and the chunks come with the first window it encodes (write_window)
    from loadcomp.processing.node import Output
    from loadcomp.proto import loadcomp_pb2 as pb
    from loadcomp.recording.stored import Recorded

CALLS = ("metadata", "write_many")
"""The writer's methods the pipe carries (and ``write_window``, :func:`write_window`)."""

def write_window(w: RecordingWriter | WriterProcess, cell: str, raw: RawColumns,
                 outputs: Sequence[Output]) -> None:
    """A window's raw messages and the node's outputs into ``w`` in log order (ties: raw first,
    then the outputs in their order); derived messages at the receive time of the sample they
    were computed from, each estimate and force sample its own message."""
    import numpy as np

    from loadcomp.processing.streams import EstimateChunk, ForceChunk
    from loadcomp.runtime.topics import ESTIMATE, FORCE, PEAK, message_class

    names, raw_ids, raw_times, payloads = raw
    topics = {t: i for i, t in enumerate(names)}
    which: list[Any] = [np.array(raw_ids, dtype=np.int64)]
    times: list[Any] = [np.array(raw_times, dtype=np.int64)]
    payloads = list(payloads)
    for o in outputs:
        if isinstance(o, (EstimateChunk, ForceChunk)):
            sub = ESTIMATE if isinstance(o, EstimateChunk) else FORCE
            k = topics.setdefault(f"{cell}/{sub}/{o.estimator}", len(topics))
            which.append(np.full(len(o), k, dtype=np.int64))
            times.append(o.recv_time_ns)
            payloads.extend(o.payloads())
        else:
            k = topics.setdefault(f"{cell}/{PEAK}/{o.estimator}", len(topics))
            which.append(np.array([k], dtype=np.int64))
            times.append(np.array([o.recv_time_ns], dtype=np.int64))
            payloads.append(o.SerializeToString())
    if not payloads:
        return
    names = list(topics)
    known = np.array([message_class(t) is not None for t in names])
    lt = np.concatenate(times)
    tid = np.concatenate(which)
    order = np.argsort(lt, kind="stable")
    order = order[known[tid[order]]]
    w.write_many(names, tid[order].tolist(), lt[order].tolist(),
                 (payloads[i] for i in order.tolist()))


class WriterProcess(FinishOnExit):
    """``RecordingWriter(output, compression=…)`` in a second process (module docstring)."""

    def __init__(self, output: str | Path, *, compression: str = "zstd") -> None:
        self._proc = subprocess.Popen(
            [sys.executable, "-m", __name__, str(output), compression],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        assert self._proc.stdin is not None
        widen_pipe(self._proc.stdin)
        self.messages = 0  # those of write_many (write_window's are counted where they are made)
        self.finished = False

    def metadata(self, name: str, data: dict[str, str]) -> None:
        self._send(("metadata", name, dict(data)))

    def write_many(self, topics: Sequence[str], which: Sequence[int], log_times: Sequence[int],
                   payloads: Iterable[bytes]) -> None:
        """As :meth:`RecordingWriter.write_many`."""
        data = list(payloads)
        self._send(("write_many", list(topics), list(which), list(log_times), data))
        self.messages += len(data)

    def write_window(self, cell: str, raw: RawColumns, outputs: Sequence[Output]) -> None:
        """:func:`write_window` made in the writing process (the outputs encoded there)."""
        self._send(("write_window", cell, raw, list(outputs)))

    def _send(self, call: tuple[Any, ...]) -> None:
        if self.finished:
            raise OSError("the recording is closed")
        assert self._proc.stdin is not None
        try:
            pickle.dump(call, self._proc.stdin, protocol=pickle.HIGHEST_PROTOCOL)
        except BrokenPipeError:  # it stopped: its error says why
            self._close(None)

    def finish(self) -> None:
        """The file finished; the writing process's error, if it met one, raised here."""
        if not self.finished:
            self._close(None)

    def abandon(self) -> None:
        """Stop without finishing the file (what reached the disk stays recoverable)."""
        if not self.finished:
            try:
                self._close(("abandon",))
            except Exception:  # noqa: BLE001 - abandoning after a failure: never raises
                pass

    def _close(self, last: tuple[Any, ...] | None) -> None:
        self.finished = True
        assert self._proc.stdin is not None and self._proc.stdout is not None
        try:
            pickle.dump(last, self._proc.stdin, protocol=pickle.HIGHEST_PROTOCOL)
            self._proc.stdin.close()
        except BrokenPipeError:
            pass
        try:
            result = pickle.load(self._proc.stdout)
        except EOFError:
            result = OSError(f"the writing process stopped (exit code {self._proc.wait()})")
        self._proc.stdout.close()
        self._proc.wait()
        if isinstance(result, BaseException):
            raise result


def _serve(output: str, compression: str, inp: IO[bytes], out: IO[bytes]) -> None:
    """The writing process: make each call on one writer until None (finish) or ``abandon``;
    then None, or the error that stopped it, on ``out``."""
    result: BaseException | None = None
    try:
        w = RecordingWriter(output, compression=compression)
        try:
            while True:
                call = pickle.load(inp)
                if call is None:
                    w.finish()
                    break
                if call[0] == "abandon":
                    w.abandon()
                    break
                if call[0] == "write_window":
                    write_window(w, *call[1:])
                    continue
                if call[0] not in CALLS:
                    raise ValueError(f"not a writer call: {call[0]!r}")
                getattr(w, call[0])(*call[1:])
        except BaseException:
            w.abandon()
            raise
    except Exception as e:  # noqa: BLE001 - handed to the caller, raised there
        result = e
    pickle.dump(result, out, protocol=pickle.HIGHEST_PROTOCOL)
    out.flush()


class SessionWriter:
    """Raw messages and the node's outputs into one recording, window by window in log order
    (:func:`write_window`). Keeps the peaks.

    ``encode_there``: with a :class:`WriterProcess`, the whole window is made there (the outputs
    encoded in the writing process). A long replay gains by it: its own process is the
    bottleneck (see :data:`loadcomp.recording.replay.ENCODE_THERE_MIN_BYTES`). A simulation does
    not (its writing process becomes the tail: 3.16 → 3.35 s median): it encodes here, the
    writing process only writes."""

    def __init__(self, writer: RecordingWriter | WriterProcess, cell: str, *,
                 encode_there: bool = False) -> None:
        self.w = writer
        self.cell = cell
        self.there = encode_there and isinstance(writer, WriterProcess)
        self.peaks: dict[str, list[pb.Peak]] = {}

    def write(self, raw: Sequence[Recorded], outputs: Iterable[Output]) -> None:
        self.write_columns(raw_columns(raw), outputs)

    def write_columns(self, raw: RawColumns, outputs: Iterable[Output]) -> None:
        """A window: its raw messages as columns (topics by first appearance, as
        :func:`~loadcomp.recording.stored.raw_columns` gives them) and the node's outputs."""
        from loadcomp.proto import loadcomp_pb2 as pb

        outs = list(outputs)
        for o in outs:
            if isinstance(o, pb.Peak):
                self.peaks.setdefault(o.estimator, []).append(o)
        if not raw[1] and not outs:
            return
        if self.there:
            assert isinstance(self.w, WriterProcess)
            self.w.write_window(self.cell, raw, outs)
        else:
            write_window(self.w, self.cell, raw, outs)


__all__ = ["CALLS", "SessionWriter", "WriterProcess", "write_window"]


if __name__ == "__main__":
    _serve(sys.argv[1], sys.argv[2], sys.stdin.buffer, sys.stdout.buffer)
