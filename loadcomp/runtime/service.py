"""What every service process shares: config, Zenoh session, diag, liveliness, clean shutdown.

A service module is thin: ``main()`` calls :func:`run_service` with a body ``body(svc)`` that loops
``while not svc.stopping``. SIGTERM and SIGINT set the stop flag; the session is always closed.
The process's stdout and stderr (the launcher's ``<recording>.logs/<service>.log``) pass through
the same :class:`~loadcomp.runtime.redaction.Redactor` as its log records on the bus.

Latched topics (:data:`loadcomp.runtime.topics.LATCHED`): Zenoh keeps no last value, so their
publisher is a :class:`LatchedPublisher`, which answers a query on its key with the last message;
a late subscriber asks with :func:`request_latest`.
"""

from __future__ import annotations

import argparse
import faulthandler
import logging
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable
from typing import Protocol

import zenoh
from google.protobuf.message import Message

from loadcomp.runtime.bus import Dispatcher, Inbox, ProtoMessage, Publisher, Received, open_session
from loadcomp.runtime.config import ConfigError, PipelineConfig, load_config
from loadcomp.runtime.diag import DiagCounters
from loadcomp.runtime.logbus import install_log_handler
from loadcomp.runtime.redaction import RedactingStream, Redactor, configured_secrets
from loadcomp.runtime.signals import StopOnSignal

log = logging.getLogger("loadcomp")


def wall_ns() -> int:
    """Host wall clock (CLOCK_REALTIME), ns. Used only at the edges (ingest stamps, diag)."""
    return time.time_ns()


def mono_ns() -> int:
    return time.monotonic_ns()


class LatchedPublisher(Publisher):
    """A :class:`Publisher` that also answers a query on its key with the last message it put
    (a restarted recorder starts its new file with the current state instead of waiting for the
    next change). The reply is sent from Zenoh's query callback: one small message, no waiting."""

    def __init__(self, session: zenoh.Session, key: str, type_name: str) -> None:
        super().__init__(session, key, type_name)
        self._encoding = zenoh.Encoding.APPLICATION_PROTOBUF.with_schema(type_name)
        self._last: bytes | None = None
        self.queries = 0
        self.query_errors = 0
        self._queryable = session.declare_queryable(key, self._on_query)

    def put(self, msg: ProtoMessage) -> None:
        self.put_bytes(msg.SerializeToString())

    def put_bytes(self, payload: bytes) -> None:
        self._last = payload
        super().put_bytes(payload)

    def _on_query(self, query: zenoh.Query) -> None:
        self.queries += 1
        last = self._last
        if last is None:
            return
        try:
            query.reply(self.key, last, encoding=self._encoding)
        except Exception:  # noqa: BLE001 - Zenoh swallows callback errors; count them instead
            self.query_errors += 1


def request_latest(session: zenoh.Session, key: str,
                   on_reply: Callable[[str, bytes], None]) -> None:
    """Ask the :class:`LatchedPublisher` of ``key`` for its last message; ``on_reply(key,
    payload)`` runs in Zenoh's thread for each answer (none when nobody publishes it yet)."""

    def _on(reply: zenoh.Reply) -> None:
        sample = reply.ok
        if sample is not None:
            on_reply(str(sample.key_expr), sample.payload.to_bytes())

    session.get(key, _on)


class EventSource(Protocol):
    """Something that keeps a list of human-readable events (the node's tare keeper)."""

    def new_events(self) -> list[str]: ...


SLOW_CLOSE_S = 2.0
"""A session close slower than this is logged (the launcher kills a child after 15 s)."""


class Service:
    """The running context of one service process."""

    DIAG_PERIOD_NS = 1_000_000_000

    def __init__(self, name: str, cfg: PipelineConfig, args: argparse.Namespace) -> None:
        self.name = name
        self.cfg = cfg
        self.args = args
        self.diag = DiagCounters()
        self._stop = threading.Event()
        self._session: zenoh.Session | None = None
        self._diag_pub: Publisher | None = None
        self._diag_seq = 0
        self._next_diag_ns = 0
        self._diag_state = ""
        self._token: object | None = None
        self._session_hooks: list[Callable[[zenoh.Session], None]] = []

    # -- lifecycle --------------------------------------------------------------------------------
    @property
    def stopping(self) -> bool:
        return self._stop.is_set()

    def stop(self) -> None:
        self._stop.set()

    @property
    def stop_event(self) -> threading.Event:
        """The event :attr:`stopping` reads (set it from another thread, never from a signal
        handler: see :mod:`loadcomp.runtime.signals`)."""
        return self._stop

    def wait(self, seconds: float) -> bool:
        """Sleep up to ``seconds``; True if asked to stop meanwhile."""
        return self._stop.wait(seconds)

    @property
    def session(self) -> zenoh.Session:
        if self._session is None:
            self._session = open_session(self.cfg.zenoh)
            self._diag_pub = Publisher(
                self._session, self.cfg.key("diag", self.name), "loadcomp.Diag"
            )
            for hook in self._session_hooks:
                hook(self._session)
        return self._session

    def on_session(self, hook: Callable[[zenoh.Session], None]) -> None:
        """Call ``hook(session)`` once the Zenoh session is open (at once if it already is)."""
        self._session_hooks.append(hook)
        if self._session is not None:
            hook(self._session)

    def ready(self) -> None:
        """Declare the liveliness token ``<cell>/alive/<service>``: set up and serving."""
        if self._token is None:
            self._token = self.session.liveliness().declare_token(self.cfg.key("alive", self.name))
            log.info("ready")

    def close(self) -> None:
        if self._session is not None:
            t0 = time.monotonic()
            try:
                self.publish_diag(force=True)
            finally:
                self._session.close()
                self._session = None
                took = time.monotonic() - t0
                if took > SLOW_CLOSE_S:  # a stop the launcher may have to kill: say where
                    log.warning("closing the Zenoh session took %.1f s", took)

    # -- helpers ----------------------------------------------------------------------------------
    def publisher(self, *topic: str, type_name: str, latched: bool = False) -> Publisher:
        """A publisher on ``<cell>/<topic>``; ``latched``: a :class:`LatchedPublisher`."""
        cls = LatchedPublisher if latched else Publisher
        return cls(self.session, self.cfg.key(*topic), type_name)

    def inbox(self, topics: Iterable[str], *, maxsize: int = 0) -> Inbox:
        return Inbox(self.session, [self.cfg.key(t) for t in topics], maxsize=maxsize)

    def dispatch(self, topics: Iterable[str], handler: Callable[[Received], None]) -> Dispatcher:
        """Call ``handler`` for every sample of ``topics`` in Zenoh's thread (see Dispatcher)."""
        return Dispatcher(self.session, [self.cfg.key(t) for t in topics], handler)

    def report_events(self, source: EventSource) -> list[str]:
        """Log the source's new events (e.g. the node's tare events); a refusal or a late test
        state also becomes the diag's last error. Returns the new events."""
        events = source.new_events()
        for event in events:
            log.info("%s", event)
            if "refused" in event or "later" in event or "not compensating" in event:
                self.diag.error(event)
        return events

    def sim_epoch_ns(self) -> int:
        """The simulators' time zero: ``--epoch-ns``, now, or (``-1``) the launcher's one."""
        given = self.args.epoch_ns
        if given is None:
            return wall_ns()
        if given >= 0:
            return int(given)
        from loadcomp.proto import loadcomp_pb2 as pb
        from loadcomp.runtime.topics import SIM_EPOCH

        inbox = self.inbox([SIM_EPOCH])
        self.ready()
        try:
            while not self.stopping:
                r = inbox.get(timeout=0.1)
                if r is not None:
                    return pb.SimClock.FromString(r.payload).epoch_ns
                self.publish_diag()
        finally:
            inbox.close()
        raise SystemExit(0)

    def publish_diag(self, *, force: bool = False) -> None:
        """Publish the counters if a second has passed since the last time, the state changed
        (an error shows at once, however short), or ``force``."""
        now = wall_ns()
        if not force and now < self._next_diag_ns and self.diag.state == self._diag_state:
            return
        self._next_diag_ns = now + self.DIAG_PERIOD_NS
        self._diag_state = self.diag.state
        if self._diag_pub is None:
            _ = self.session
        assert self._diag_pub is not None
        self._diag_seq += 1
        self._diag_pub.put(self.diag.to_message(self.name, self._diag_seq, now))


def service_argparser(name: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=f"python -m services.{name}")
    p.add_argument("--config", default="pipeline.yaml", help="pipeline file")
    p.add_argument(
        "--epoch-ns",
        type=int,
        default=None,
        help="simulation epoch (wall ns); default: now, or -1 to wait for <cell>/sim/epoch",
    )
    return p


def run_service(
    name: str,
    body: Callable[[Service], None],
    argv: list[str] | None = None,
    parser: argparse.ArgumentParser | None = None,
) -> int:
    """Parse args, load the config, run ``body`` until SIGTERM/SIGINT (exit code 0 when clean)."""
    redact = Redactor()  # secret-shaped text at once; the configured values once the file is read
    streams = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = (RedactingStream(s, redact) for s in streams)
    try:
        return _run(name, body, argv, parser, redact)
    finally:
        for stream in (sys.stdout, sys.stderr):
            stream.flush()
        sys.stdout, sys.stderr = streams


def _run(
    name: str,
    body: Callable[[Service], None],
    argv: list[str] | None,
    parser: argparse.ArgumentParser | None,
    redact: Redactor,
) -> int:
    logging.basicConfig(
        level=logging.INFO,
        stream=sys.stderr,
        format=f"%(asctime)s {name} %(levelname)s %(message)s",
    )
    args = (parser or service_argparser(name)).parse_args(argv)
    try:
        cfg = load_config(args.config)
    except ConfigError as err:
        log.error("%s", err)
        return 2
    redact.learn(configured_secrets(cfg))
    svc = Service(name, cfg, args)
    memory_trace = _MemoryTrace.from_env()
    # log records → <cell>/log/<name> (foxglove.Log)
    log_handler = install_log_handler(name, cfg, svc.on_session, redact)

    faulthandler.register(signal.SIGUSR1, all_threads=True)  # the launcher's "why are you stuck"
    with StopOnSignal(svc.stop_event):  # SIGTERM/SIGINT: the stop flag, set off the main thread
        try:
            body(svc)
        except Exception:
            log.exception("%s failed", name)
            return 1
        finally:
            if svc.stopping:  # the stop's timeline in the log: asked, body done, closed
                log.info("stopping")
            if memory_trace is not None:
                memory_trace.report()
            log_handler.close()  # publishes what is queued, before the session closes
            svc.close()
    return 0


class _MemoryTrace:
    """``LOADCOMP_TRACEMALLOC=S``: trace Python allocations; at exit, log the 15 sites that grew
    most since S seconds after start (a maintainer's leak hunt; slows the service down)."""

    def __init__(self, after_s: float) -> None:
        import tracemalloc

        self._tm = tracemalloc
        tracemalloc.start(12)
        self._base: tracemalloc.Snapshot | None = None
        timer = threading.Timer(after_s, self._take)
        timer.daemon = True
        timer.start()

    @classmethod
    def from_env(cls) -> _MemoryTrace | None:
        import os

        raw = os.environ.get("LOADCOMP_TRACEMALLOC")
        return cls(float(raw)) if raw else None

    def _take(self) -> None:
        self._base = self._tm.take_snapshot()

    def report(self) -> None:
        if self._base is None:
            return
        now = self._tm.take_snapshot()
        cur, _ = self._tm.get_traced_memory()
        log.info("tracemalloc: %.2f MB traced now", cur / 2**20)
        for stat in now.compare_to(self._base, "traceback")[:15]:
            log.info("tracemalloc: %s\n%s", stat, "\n".join(stat.traceback.format()[-6:]))


def serialized(msg: Message) -> bytes:
    return msg.SerializeToString()
