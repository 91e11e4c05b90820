"""``loadcomp play``: publish a recording back onto Zenoh at its recorded pace (``ros2 bag play``).

Messages go out in ``log_time`` order (ties in file order), each on its recorded topic (= Zenoh
key) with its recorded payload bytes unchanged and the protobuf schema name as the Zenoh encoding,
so live services (estimator, compensator, recorder, foxglove_bridge, …) run against it as against
the cell.
Pacing: message k is sent at ``t0 + (log_time_k − log_time_0) / rate`` on the monotonic clock; the
only wall-clock/monotonic use is this pacing (play is a live tool; offline, deterministic replay is
``loadcomp replay``). Congestion control is BLOCK, as for the live publishers: nothing is dropped on
the way out.

Before the first message, play waits up to ``wait_s`` for a subscriber to match one of its
publishers (Zenoh would otherwise drop what is sent before the routes exist).
"""

from __future__ import annotations

import threading
import time
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

import zenoh
from mcap.exceptions import McapError
from mcap.reader import make_reader

from loadcomp.runtime.bus import open_session
from loadcomp.runtime.config import PipelineConfig
from loadcomp.runtime.topics import relative

MAGIC = b"\x89MCAP0\r\n"


class PlayError(Exception):
    """The recording cannot be played (missing, unfinished, no topic selected); nothing was sent."""


@dataclass
class PlayReport:
    """What was published: counts per topic, the recorded span and the wall time it took (s)."""

    path: Path
    rate: float
    published: int = 0
    per_topic: Counter[str] = field(default_factory=Counter)
    first_ns: int | None = None
    last_ns: int | None = None
    elapsed_s: float = 0.0
    subscribers_matched: bool = False
    interrupted: bool = False

    @property
    def recorded_s(self) -> float:
        if self.first_ns is None or self.last_ns is None:
            return 0.0
        return (self.last_ns - self.first_ns) / 1e9


def select_topics(topics: Iterable[str], patterns: list[str] | None) -> list[str]:
    """The topics matching any pattern: a Zenoh key expression over the full topic
    (``cell1/robot/**``) or over the topic without its cell prefix (``robot/pose``, ``force/*``)."""
    all_topics = sorted(set(topics))
    if not patterns:
        return all_topics
    try:
        exprs = [zenoh.KeyExpr(p.strip().strip("/")) for p in patterns if p.strip()]
    except Exception as err:  # noqa: BLE001 - zenoh raises its own error type
        raise PlayError(f"--topics: not a valid key expression: {err}") from None
    chosen = [
        t for t in all_topics
        if any(e.intersects(zenoh.KeyExpr(t)) or e.intersects(zenoh.KeyExpr(relative(t)))
               for e in exprs)
    ]
    if not chosen:
        raise PlayError(
            f"--topics {patterns}: no topic of the recording matches; it has {all_topics}"
        )
    return chosen


def play(
    path: str | Path,
    cfg: PipelineConfig,
    *,
    rate: float = 1.0,
    topics: list[str] | None = None,
    wait_s: float = 2.0,
    linger_s: float = 0.5,
    stop: threading.Event | None = None,
    clock: Callable[[], float] = time.monotonic,
) -> PlayReport:
    """Publish ``path`` onto the Zenoh of ``cfg``; returns when done or when ``stop`` is set.

    ``rate``: speed factor (2.0 = twice as fast); ``wait_s``: longest wait for a subscriber, s;
    ``linger_s``: time left for the last samples to leave before the session closes, s.
    """
    if not rate > 0:
        raise PlayError(f"--rate must be > 0 (got {rate})")
    p = Path(path)
    stop = stop or threading.Event()
    try:
        f = open(p, "rb")  # noqa: SIM115 - closed below
    except OSError as err:
        raise PlayError(f"{p}: {err.strerror or err}") from None
    with f:
        head = f.read(8)
        f.seek(-8 if p.stat().st_size >= 16 else 0, 2)
        tail = f.read(8)
        f.seek(0)
        if head != MAGIC:
            raise PlayError(f"{p}: not a readable MCAP file (bad magic {head!r})")
        if tail != MAGIC:
            raise PlayError(f"{p}: unfinished file (no footer); run `loadcomp recover {p}` first")
        try:
            reader = make_reader(f)
            summary = reader.get_summary()
        except (McapError, ValueError, EOFError) as err:
            raise PlayError(f"{p}: not a readable MCAP file ({err})") from None
        if summary is None:
            raise PlayError(f"{p}: unfinished file (no summary); run `loadcomp recover {p}` first")
        chosen = select_topics((c.topic for c in summary.channels.values()), topics)
        encodings = {}
        for ch in summary.channels.values():
            schema = summary.schemas.get(ch.schema_id)
            if ch.message_encoding == "protobuf" and schema is not None:
                encodings[ch.topic] = zenoh.Encoding.APPLICATION_PROTOBUF.with_schema(schema.name)
            else:
                encodings[ch.topic] = zenoh.Encoding.APPLICATION_OCTET_STREAM
        report = PlayReport(p, rate)
        session = open_session(cfg.zenoh)
        try:
            pubs = {
                t: session.declare_publisher(
                    t, encoding=encodings[t], congestion_control=zenoh.CongestionControl.BLOCK
                )
                for t in chosen
            }
            report.subscribers_matched = _wait_matching(list(pubs.values()), wait_s, stop)
            t0: float | None = None
            log0 = 0
            try:
                for _schema, channel, message in reader.iter_messages(
                    topics=chosen, log_time_order=True
                ):
                    if t0 is None:
                        t0, log0 = clock(), message.log_time
                        report.first_ns = message.log_time
                    delay = t0 + (message.log_time - log0) / 1e9 / rate - clock()
                    if delay > 0 and stop.wait(delay):
                        report.interrupted = True
                        break
                    if stop.is_set():
                        report.interrupted = True
                        break
                    pubs[channel.topic].put(message.data)
                    report.published += 1
                    report.per_topic[channel.topic] += 1
                    report.last_ns = message.log_time
            except (McapError, EOFError) as err:
                raise PlayError(f"{p}: damaged after {report.published} messages ({err}); "
                                f"run `loadcomp recover {p}`") from None
            report.elapsed_s = 0.0 if t0 is None else clock() - t0
            stop.wait(linger_s)
            for pub in pubs.values():
                pub.undeclare()
        finally:
            session.close()
    return report


def _wait_matching(pubs: list[zenoh.Publisher], wait_s: float, stop: threading.Event) -> bool:
    deadline = time.monotonic() + wait_s
    while True:
        # the stub says bool; zenoh 1.10 returns a MatchingStatus with ``.matching``
        if any(bool(getattr(pub.matching_status, "matching", False)) for pub in pubs):
            return True
        if time.monotonic() >= deadline or stop.wait(0.02):
            return False
