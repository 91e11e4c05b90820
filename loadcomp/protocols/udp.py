"""Small UDP helpers shared by the simulators and the ingest services, and seeded datagram loss."""

from __future__ import annotations

import hashlib
import socket
from dataclasses import dataclass


def bind_udp(
    host: str, port: int, *, timeout_s: float | None = 0.01, rcvbuf: int = 4 << 20
) -> socket.socket:
    """A bound UDP socket with a large receive buffer (a backlog beats a loss).

    ``timeout_s``: ``recvfrom`` timeout, s (None: blocking). ``rcvbuf``: requested SO_RCVBUF, bytes
    (the kernel may cap it at ``net.core.rmem_max``).
    """
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
        s.bind((host, port))
    except OSError:
        s.close()
        raise
    s.settimeout(timeout_s)
    return s


def drop_decision(seed: int, key: int, fraction: float) -> bool:
    """True if the datagram identified by ``key`` is to be dropped (probability ``fraction``).

    A pure function of ``(seed, key)``: the same seed drops the same datagrams in every run and
    every process, so a test can recompute exactly which sequence numbers a simulator dropped.
    Keyed by blake2b of the two integers (uniform in [0, 1) to 2^-64).
    """
    if fraction <= 0.0:
        return False
    digest = hashlib.blake2b(
        seed.to_bytes(8, "big", signed=True) + (key % (1 << 64)).to_bytes(8, "big"),
        digest_size=8,
    ).digest()
    return int.from_bytes(digest, "big") / float(1 << 64) < fraction


@dataclass
class DropFilter:
    """Seeded loss injection for a simulator: ``drops(key)`` decides and counts.

    ``dropped``: datagrams dropped so far. ``head``: drops before the first datagram sent (a
    receiver cannot see those as a gap). ``tail``: drops since the last datagram sent (nor those,
    until the next one arrives). A receiver that saw everything else counts
    ``dropped - head - tail`` missing sequence numbers (``dropped - tail`` when it knows the number
    the stream must start with).
    """

    fraction: float = 0.0
    seed: int = 0
    dropped: int = 0
    sent: int = 0
    head: int = 0
    tail: int = 0

    def drops(self, key: int) -> bool:
        """Decide for one datagram; count it as dropped or sent."""
        if drop_decision(self.seed, key, self.fraction):
            self.dropped += 1
            self.tail += 1
            if self.sent == 0:
                self.head += 1
            return True
        self.sent += 1
        self.tail = 0
        return False

    def new_session(self) -> None:
        """The receiver starts over (e.g. a new RDT start command): head/tail count afresh."""
        self.sent = 0
        self.head = 0
        self.tail = 0
