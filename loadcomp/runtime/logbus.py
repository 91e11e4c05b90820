"""Service logs on the bus: Python log records → ``foxglove.Log`` on ``<cell>/log/<service>``.

:class:`ZenohLogHandler` is installed on the root logger by
:func:`loadcomp.runtime.service.run_service`.
``emit`` never touches Zenoh: it formats the record, redacts secrets and puts the serialized message
on a bounded queue (``put_nowait``; a full queue drops the record and counts it). One daemon thread
of ours drains the queue into a Zenoh publisher, so a log call made from inside a Zenoh callback (or
from the live path) never calls Zenoh and never waits. The recorder writes these messages with the
well-known ``foxglove.Log`` schema, so Foxglove's Log panel shows them.

Credentials are never published: the process's :class:`~loadcomp.runtime.redaction.Redactor` (the
same one that redacts its stdout/stderr, i.e. the child log file) replaces the configured secrets
and anything secret-shaped by ``***`` before a record leaves the process.
"""

from __future__ import annotations

import logging
import queue
import threading
from collections.abc import Callable

import zenoh
from foxglove_schemas_protobuf.Log_pb2 import Log as FoxgloveLog

from loadcomp.runtime.config import PipelineConfig
from loadcomp.runtime.redaction import Redactor, configured_secrets
from loadcomp.runtime.topics import LOG

__all__ = ["Redactor", "ZenohLogHandler", "configured_secrets", "foxglove_level",
           "install_log_handler", "record_to_log"]

LOG_SCHEMA = "foxglove.Log"
QUEUE_MAX = 1000  # records waiting for the publisher thread

_LEVELS = (
    (logging.CRITICAL, FoxgloveLog.FATAL),
    (logging.ERROR, FoxgloveLog.ERROR),
    (logging.WARNING, FoxgloveLog.WARNING),
    (logging.INFO, FoxgloveLog.INFO),
    (logging.DEBUG, FoxgloveLog.DEBUG),
)


def foxglove_level(levelno: int) -> int:
    """Python logging level → ``foxglove.Log.Level`` (DEBUG 1 … FATAL 5)."""
    for py, fg in _LEVELS:
        if levelno >= py:
            return int(fg)
    return int(FoxgloveLog.UNKNOWN)


def record_to_log(record: logging.LogRecord, name: str, text: str) -> FoxgloveLog:
    """One ``foxglove.Log``: ``timestamp`` = the record's creation time (wall clock, s → ns)."""
    msg = FoxgloveLog(
        level=foxglove_level(record.levelno),  # type: ignore[arg-type]
        message=text,
        name=name,
        file=record.pathname,
        line=record.lineno,
    )
    ns = int(record.created * 1e9)
    msg.timestamp.seconds, msg.timestamp.nanos = divmod(ns, 1_000_000_000)
    return msg


class ZenohLogHandler(logging.Handler):
    """Queues log records as serialized ``foxglove.Log``; a thread of its own publishes them."""

    def __init__(
        self, name: str, *, redact: Redactor | None = None, maxsize: int = QUEUE_MAX,
        level: int = logging.INFO,
    ) -> None:
        super().__init__(level)
        self.service = name
        self.redact = redact or Redactor()
        self.setFormatter(logging.Formatter("%(message)s"))
        # Zenoh's own records (if routed to Python logging) would loop back through the publisher
        self.addFilter(lambda r: not r.name.startswith("zenoh"))
        self._q: queue.Queue[bytes] = queue.Queue(maxsize)
        self._pub: zenoh.Publisher | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self.dropped = 0  # records that did not fit the queue
        self.published = 0
        self.publish_errors = 0

    # -- producer side (any thread, Zenoh callbacks included): no Zenoh, no waiting -----------
    def emit(self, record: logging.LogRecord) -> None:
        try:
            text = self.redact(self.format(record))
            payload = record_to_log(record, self.service, text).SerializeToString()
            self._q.put_nowait(payload)
        except queue.Full:
            self.dropped += 1
        except Exception:  # noqa: BLE001 - logging must never raise into the caller
            self.handleError(record)

    def pending(self) -> int:
        return self._q.qsize()

    # -- publisher side ----------------------------------------------------------------------
    def attach(self, session: zenoh.Session, key: str) -> None:
        """Declare the publisher on ``key`` and start the publishing thread (once)."""
        if self._pub is not None:
            return
        self._pub = session.declare_publisher(
            key,
            encoding=zenoh.Encoding.APPLICATION_PROTOBUF.with_schema(LOG_SCHEMA),
            congestion_control=zenoh.CongestionControl.BLOCK,
        )
        self._thread = threading.Thread(target=self._run, name="logbus", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        assert self._pub is not None
        while True:
            try:
                payload = self._q.get(timeout=0.05)
            except queue.Empty:
                if self._stop.is_set():
                    return
                continue
            try:
                self._pub.put(payload)
                self.published += 1
            except Exception:  # noqa: BLE001 - never log from here (it would feed itself)
                self.publish_errors += 1

    def close(self, timeout_s: float = 2.0) -> None:
        """Publish what is queued (up to ``timeout_s``), stop the thread, detach from logging."""
        logging.getLogger().removeHandler(self)
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
            self._thread = None
        if self._pub is not None:
            try:
                self._pub.undeclare()
            except Exception:  # noqa: BLE001 - the session may be gone already
                pass
            self._pub = None
        super().close()


def install_log_handler(name: str, cfg: PipelineConfig,
                        on_session: Callable[[Callable[[zenoh.Session], None]], None],
                        redact: Redactor | None = None) -> ZenohLogHandler:
    """Attach a :class:`ZenohLogHandler` for service ``name`` to the root logger; it publishes
    once ``on_session`` hands it the service's session. ``redact``: the process's redactor
    (default: one built from the pipeline's secrets)."""
    handler = ZenohLogHandler(name, redact=redact or Redactor(configured_secrets(cfg)))
    logging.getLogger().addHandler(handler)
    on_session(lambda s: handler.attach(s, cfg.key(LOG, name)))
    return handler
