"""Set a stop event on SIGTERM/SIGINT without taking a lock in the signal handler.

A Python signal handler runs in the main thread between two bytecodes, possibly while that
thread holds the lock inside the very :class:`threading.Event` the handler would set
(``Event.wait`` holds it on the way in and out of its wait). ``Event.set()`` in the handler then
waits for a lock its own thread holds, and the process hangs until it is killed. That is how
``accel_ingest``, which waits on its stop event a hundred times a second, twice failed to stop
within the launcher's 15 s grace in CI (reproduced by signalling a loop of ``Event.wait``).

So the Python handler here does nothing. The interpreter's C-level handler writes the signal's
number to a wakeup socket (:func:`signal.set_wakeup_fd`), and a thread of our own, blocked on
the other end, sets the event. That thread takes the event's lock like any other thread: it
waits for the main thread to let go of it, never for itself.
"""

from __future__ import annotations

import signal
import socket
import threading
from collections.abc import Iterable
from types import FrameType, TracebackType
from typing import Any

STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT)


def _ignore(_signum: int, _frame: FrameType | None) -> None:
    """The Python-level handler: none of the default action, no work, no lock."""


class StopOnSignal:
    """``with StopOnSignal(event):`` SIGTERM or SIGINT sets ``event`` (main thread only).

    On leaving, the previous handlers and wakeup descriptor are restored and the thread ends.
    """

    def __init__(self, event: threading.Event, signals: Iterable[int] = STOP_SIGNALS) -> None:
        self.event = event
        self.signals = tuple(signals)
        self._old: dict[int, Any] = {}
        self._old_fd = -1
        self._read: socket.socket | None = None
        self._write: socket.socket | None = None
        self._thread: threading.Thread | None = None

    def __enter__(self) -> StopOnSignal:
        self._read, self._write = socket.socketpair()
        self._write.setblocking(False)  # set_wakeup_fd requires it
        self._thread = threading.Thread(target=self._watch, name="stop-on-signal", daemon=True)
        self._thread.start()
        self._old_fd = signal.set_wakeup_fd(self._write.fileno(), warn_on_full_buffer=False)
        for s in self.signals:
            self._old[s] = signal.signal(s, _ignore)
        return self

    def _watch(self) -> None:
        assert self._read is not None
        wanted = {int(s) for s in self.signals}
        while data := self._read.recv(64):  # b"" once __exit__ closes the other end
            if wanted.intersection(data):
                self.event.set()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        for s, old in self._old.items():
            signal.signal(s, old)
        signal.set_wakeup_fd(self._old_fd)
        assert self._write is not None and self._read is not None and self._thread is not None
        self._write.close()
        self._thread.join(1.0)
        self._read.close()
