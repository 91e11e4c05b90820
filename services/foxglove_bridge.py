"""foxglove_bridge: the live Zenoh topics → a Foxglove WebSocket server (foxglove-sdk).

Connect the Foxglove app to ``ws://127.0.0.1:8765`` (``foxglove_bridge.host``/``port``;
subprotocol ``foxglove.sdk.v1``) to watch a running cell; load ``foxglove/loadcomp-layout.json``.
Every ``<cell>/<topic>`` message becomes a channel named like the Zenoh key (= the MCAP topic of
the recordings, so one layout serves both) with the protobuf schema and its complete
FileDescriptorSet; ``log_time`` = the message's ``recv_time_ns`` (``foxglove.Log``: its timestamp).

Off by default (``services: {foxglove_bridge: {enabled: true}}`` turns it on). Zenoh callbacks only
enqueue (bounded queue, drops counted on ``<cell>/diag/foxglove_bridge``); the SDK keeps a bounded
backlog per WebSocket client and drops the oldest data for a slow client, so neither Foxglove nor
this service can slow the live path.
"""

from __future__ import annotations

import logging
import sys

import foxglove
from foxglove.websocket import ChannelView, Client, ServerListener
from google.protobuf.message import Message

from loadcomp.recording.foxglove_layout import foxglove_schema
from loadcomp.recording.mcapio import log_time_of
from loadcomp.runtime.service import Service, run_service, wall_ns
from loadcomp.runtime.topics import BATCHES, batch_topic, message_class, unbatched

log = logging.getLogger("loadcomp")


class _Listener(ServerListener):
    """Counts WebSocket subscriptions (``foxglove.websocket.ServerListener``)."""

    def __init__(self) -> None:
        self.subscriptions = 0

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        self.subscriptions += 1

    def on_unsubscribe(self, client: Client, channel: ChannelView) -> None:
        self.subscriptions = max(0, self.subscriptions - 1)


class Relay:
    """Zenoh samples → SDK channels, one per topic, created when the topic first appears."""

    def __init__(self, context: foxglove.Context, svc: Service) -> None:
        self.ctx = context
        self.svc = svc
        self.channels: dict[str, foxglove.Channel] = {}

    def channel(self, topic: str, cls: type[Message]) -> foxglove.Channel:
        ch = self.channels.get(topic)
        if ch is None:
            ch = foxglove.Channel(
                topic, schema=foxglove_schema(cls), message_encoding="protobuf", context=self.ctx
            )
            self.channels[topic] = ch
            log.info("relaying %s (%s)", topic, cls.DESCRIPTOR.full_name)
        return ch

    def on_sample(self, key: str, payload: bytes) -> None:
        d = self.svc.diag
        cls = message_class(key)
        if cls is None:
            d.rejected += 1
            return
        try:
            msg = cls.FromString(payload)
        except Exception as err:  # noqa: BLE001 - count, never crash
            d.malformed += 1
            d.error(f"{key}: undecodable {cls.DESCRIPTOR.full_name}: {err}")
            return
        d.received += 1
        if isinstance(msg, BATCHES):  # bus only: Foxglove plots the per-sample topics
            for k, m in unbatched(key, msg):
                self.channel(k, type(m)).log(m.SerializeToString(),
                                             log_time=log_time_of(m, wall_ns()))
                d.published += 1
            return
        self.channel(key, cls).log(payload, log_time=log_time_of(msg, wall_ns()))
        d.published += 1


def body(svc: Service) -> None:
    st = svc.cfg.foxglove_bridge
    ctx = foxglove.Context()
    listener = _Listener()
    try:
        server = foxglove.start_server(
            name=f"loadcomp {svc.cfg.cell}", host=st.host, port=st.port, context=ctx,
            server_listener=listener,
        )
    except Exception as err:
        raise RuntimeError(f"cannot serve WebSocket on {st.host}:{st.port}: {err}") from err
    log.info("Foxglove WebSocket server on ws://%s:%d", st.host, server.port)
    relay = Relay(ctx, svc)
    batches = [b for b in map(batch_topic, st.topics) if b is not None and b not in st.topics]
    inbox = svc.inbox([*st.topics, *batches], maxsize=st.queue_max)
    svc.diag.extra["port"] = server.port
    svc.ready()
    try:
        while not svc.stopping:
            r = inbox.get(timeout=0.1)
            if r is not None:
                relay.on_sample(r.key, r.payload)
            svc.diag.dropped = inbox.dropped
            svc.diag.extra["queue"] = inbox.qsize()
            svc.diag.extra["channels"] = len(relay.channels)
            svc.diag.extra["subscriptions"] = listener.subscriptions
            svc.publish_diag()
    finally:
        inbox.close()
        server.stop()


def main(argv: list[str] | None = None) -> int:
    return run_service("foxglove_bridge", body, argv)


if __name__ == "__main__":
    sys.exit(main())
