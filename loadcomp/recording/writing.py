"""A recording written in a second process: :class:`~loadcomp.recording.mcapio.RecordingWriter`'s
calls handed over a pipe, for a replay whose own process computes.

foxglove-sdk's writer costs about 1.5 µs a message, and a replay with four estimators writes
about 7500 messages per second of cell, so in one process writing is about a third of a
replay's time. :class:`WriterProcess` takes the same calls (``metadata``, ``write_many``) and
pickles them to ``python -m loadcomp.recording.writing OUTPUT COMPRESSION``. That process makes
them, in the same order, on one ``RecordingWriter``: the same calls in the same order give the
same bytes as in one process. It imports the writer and the message types only.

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
from typing import IO, Any

from loadcomp.recording.mcapio import FinishOnExit, RecordingWriter

CALLS = ("metadata", "write_many")
"""The writer's methods the pipe carries."""


class WriterProcess(FinishOnExit):
    """``RecordingWriter(output, compression=…)`` in a second process (module docstring)."""

    def __init__(self, output: str | Path, *, compression: str = "zstd") -> None:
        self._proc = subprocess.Popen(
            [sys.executable, "-m", __name__, str(output), compression],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        self.messages = 0
        self.finished = False

    def metadata(self, name: str, data: dict[str, str]) -> None:
        self._send(("metadata", name, dict(data)))

    def write_many(self, topics: Sequence[str], which: Sequence[int], log_times: Sequence[int],
                   payloads: Iterable[bytes]) -> None:
        """As :meth:`RecordingWriter.write_many`."""
        data = list(payloads)
        self._send(("write_many", list(topics), list(which), list(log_times), data))
        self.messages += len(data)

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


__all__ = ["CALLS", "WriterProcess"]


if __name__ == "__main__":
    _serve(sys.argv[1], sys.argv[2], sys.stdin.buffer, sys.stdout.buffer)
