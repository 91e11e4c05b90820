"""Zenoh plumbing: one config builder, protobuf publishers and two ways to subscribe.

Every session disables multicast scouting and uses explicit loopback endpoints unless the pipeline
file says otherwise (network rule: traffic stays on 127.0.0.0/8 by default).

- :class:`Inbox`: callbacks only enqueue (O(µs)); the service reads the queue in its own loop.
  For services whose work per sample is not small (the recorder, the bridges).
- :class:`Dispatcher`: the service's handler runs in Zenoh's receive thread itself, one sample at
  a time under a lock, and publishes from there (zenoh-python's ``z_pong`` shape): no queue and no
  hand-over to another thread on the latency path. For the processing stages (estimator,
  compensator), whose work per sample is a few µs.
"""

from __future__ import annotations

import json
import logging
import queue
import struct
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, Protocol

import zenoh

from loadcomp.runtime.config import ZenohSettings


class ProtoMessage(Protocol):
    DESCRIPTOR: Any

    def SerializeToString(self) -> bytes: ...  # noqa: N802 (protobuf's name)


def zenoh_config(settings: ZenohSettings, *, router: bool = False) -> zenoh.Config:
    """Build the Zenoh config of a service (``router=True``: the router service)."""
    conf = zenoh.Config()
    conf.insert_json5("scouting/multicast/enabled", "false")
    # Batching stays on: samples published while the link is busy share a frame (see Publisher).
    conf.insert_json5("transport/link/tx/queue/batching/enabled", "true")
    # No shared-memory transport. By default Zenoh gives every publishing process a 16 MB pool
    # in /dev/shm once one of its samples exceeds 3 KB (a burst of wrenches, forces), and every
    # subscriber maps the sender's pool. The pools fill page by page, so a service's memory
    # grows in 16 MB steps during its first minutes (17–52 MB per service in a 1 kHz bench).
    # Our samples are a few hundred bytes, and loopback TCP carries them
    # (`zenoh.extra: {"transport/shared_memory/enabled": true}` turns the pools back on).
    conf.insert_json5("transport/shared_memory/enabled", "false")
    if router:
        conf.insert_json5("mode", json.dumps("router"))
        conf.insert_json5("listen/endpoints", json.dumps(settings.router_listen))
        conf.insert_json5("connect/endpoints", json.dumps([]))
    else:
        conf.insert_json5("mode", json.dumps(settings.mode))
        conf.insert_json5("listen/endpoints",
                          json.dumps(settings.listen if settings.mode == "peer" else []))
        conf.insert_json5("connect/endpoints", json.dumps(settings.connect))
        # like a client, a peer that cannot reach the router (down, refused credentials) fails to
        # open instead of running on alone, unseen
        conf.insert_json5("connect/timeout_ms", "0")
        conf.insert_json5("connect/exit_on_failure", "true")
    password = settings.password()
    if settings.user and password is not None:
        conf.insert_json5("transport/auth/usrpwd/user", json.dumps(settings.user))
        conf.insert_json5("transport/auth/usrpwd/password", json.dumps(password))
    if router and settings.dictionary_file is not None:
        conf.insert_json5(
            "transport/auth/usrpwd/dictionary_file", json.dumps(str(settings.dictionary_file))
        )
    tls = "transport/link/tls/"
    if settings.tls_root_ca is not None:
        conf.insert_json5(tls + "root_ca_certificate", json.dumps(str(settings.tls_root_ca)))
    if router and settings.tls_certificate is not None and settings.tls_private_key is not None:
        conf.insert_json5(tls + "listen_certificate", json.dumps(str(settings.tls_certificate)))
        conf.insert_json5(tls + "listen_private_key", json.dumps(str(settings.tls_private_key)))
    for key, value in settings.extra.items():
        conf.insert_json5(key, json.dumps(value))
    return conf


def open_session(settings: ZenohSettings, *, router: bool = False) -> zenoh.Session:
    return zenoh.open(zenoh_config(settings, router=router))


_STAMP = struct.Struct("<q")


def publish_stamp(attachment: zenoh.ZBytes | None) -> int | None:
    """The publisher's wall-clock ns carried in the attachment (None when absent or foreign)."""
    if attachment is None:
        return None
    raw = attachment.to_bytes()
    return _STAMP.unpack(raw)[0] if len(raw) == _STAMP.size else None


class Publisher:
    """Publishes protobuf messages of one type on one key, lossless (congestion control BLOCK).

    Every sample carries the publisher's wall-clock time (int64 ns, little endian) as its Zenoh
    attachment: the pipeline benchmark measures per-hop latency with it; nothing else depends on it.
    """

    def __init__(self, session: zenoh.Session, key: str, type_name: str) -> None:
        self.key = key
        self._pub = session.declare_publisher(
            key,
            encoding=zenoh.Encoding.APPLICATION_PROTOBUF.with_schema(type_name),
            congestion_control=zenoh.CongestionControl.BLOCK,
            # not express: a sample on an idle link still leaves at once (measured: same latency),
            # and a burst (a buffered RDT datagram, the forces one estimate releases) shares TCP
            # frames: ~3x less CPU per sample on both ends
            express=False,
        )
        self.count = 0

    def put(self, msg: ProtoMessage) -> None:
        self._pub.put(msg.SerializeToString(), attachment=_STAMP.pack(time.time_ns()))
        self.count += 1

    def put_bytes(self, payload: bytes) -> None:
        self._pub.put(payload, attachment=_STAMP.pack(time.time_ns()))
        self.count += 1


@dataclass(frozen=True, slots=True)
class Received:
    key: str
    payload: bytes
    encoding: str
    pub_time_ns: int | None = None  # the publisher's stamp (see Publisher)
    arrival_ns: int = 0  # wall clock when the callback ran


class Inbox:
    """Several subscriptions feeding one FIFO queue, in arrival order."""

    def __init__(
        self, session: zenoh.Session, key_exprs: Iterable[str], *, maxsize: int = 0
    ) -> None:
        """``maxsize`` > 0 bounds the queue: what does not fit is dropped and counted."""
        self._q: queue.SimpleQueue[Received] = queue.SimpleQueue()  # C, no Condition per put
        self._maxsize = maxsize
        self.callback_errors = 0
        self.dropped = 0
        self._subs = [session.declare_subscriber(k, self._on_sample) for k in key_exprs]

    def _on_sample(self, sample: zenoh.Sample) -> None:
        try:
            if self._maxsize and self._q.qsize() >= self._maxsize:
                self.dropped += 1
                return
            self._q.put_nowait(_received(sample))
        except Exception:  # noqa: BLE001 - Zenoh swallows callback errors; count them instead
            self.callback_errors += 1

    def get(self, timeout: float | None) -> Received | None:
        """Next sample, or None after ``timeout`` seconds."""
        try:
            return self._q.get(timeout=timeout)
        except queue.Empty:
            return None

    def get_nowait(self) -> Received | None:
        try:
            return self._q.get_nowait()
        except queue.Empty:
            return None

    def qsize(self) -> int:
        return self._q.qsize()

    def close(self) -> None:
        for s in self._subs:
            s.undeclare()
        self._subs = []


def _received(sample: zenoh.Sample) -> Received:
    return Received(
        str(sample.key_expr),
        sample.payload.to_bytes(),
        str(sample.encoding),
        publish_stamp(sample.attachment),
        time.time_ns(),
    )


class Dispatcher:
    """Several subscriptions calling ``handler(received)`` in Zenoh's receive threads, serialised.

    Samples are handled in arrival order, one at a time (``lock``; take it to read or change the
    handler's state from another thread). An exception in the handler is counted in
    ``handler_errors`` and logged (the first few), never propagated into Zenoh.
    """

    def __init__(
        self,
        session: zenoh.Session,
        key_exprs: Iterable[str],
        handler: Callable[[Received], None],
    ) -> None:
        self.lock = threading.Lock()
        self.handler_errors = 0
        self._handler = handler
        self._subs = [session.declare_subscriber(k, self._on_sample) for k in key_exprs]

    def _on_sample(self, sample: zenoh.Sample) -> None:
        with self.lock:
            try:
                self._handler(_received(sample))
            except Exception:  # noqa: BLE001 - Zenoh swallows callback errors; count them instead
                self.handler_errors += 1
                if self.handler_errors <= 5:
                    logging.getLogger("loadcomp").exception("handler failed")

    def close(self) -> None:
        """Stop the subscriptions; a handler already running finishes first."""
        for s in self._subs:
            s.undeclare()
        self._subs = []
        with self.lock:
            pass
