"""Small UDP helpers shared by the simulators and the ingest services, and seeded datagram loss."""

from __future__ import annotations

import hashlib
import select
import socket
import struct
import time
from dataclasses import dataclass

SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)
"""Linux: stamp each received datagram with its arrival time (CLOCK_REALTIME, timespec)."""
_STAMP = struct.Struct("@qq")
_MAX_AGE_NS = 10_000_000_000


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
    try:
        s.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
    except OSError:  # not Linux: receive() falls back to the time it reads the datagram
        pass
    return s


def drained(sock: socket.socket) -> bool:
    """Nothing is waiting on ``sock`` (so a silence measured on the clock just before is real)."""
    return not select.select([sock], [], [], 0)[0]


@dataclass(frozen=True, slots=True)
class Datagram:
    """One received datagram: payload, sender, and its arrival (wall and monotonic ns)."""

    data: bytes
    source: tuple[str, int]
    wall_ns: int
    mono_ns: int


def receive(sock: socket.socket, bufsize: int = 65535) -> Datagram:
    """``recvmsg`` one datagram with its kernel arrival stamp (raises like ``recvfrom``).

    The kernel stamps the datagram when it arrives, so the arrival time does not depend on when
    this process gets to read it (a stall, a backlog): ``wall_ns`` is that stamp,
    ``mono_ns`` the monotonic clock at the same instant (now minus the datagram's age). Without a
    stamp (or with one more than 10 s off, a clock step) both are the time of reading.
    """
    data, ancdata, _flags, addr = sock.recvmsg(bufsize, 64)
    wall, mono = time.time_ns(), time.monotonic_ns()
    for level, kind, payload in ancdata:
        if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS and len(payload) >= _STAMP.size:
            sec, nsec = _STAMP.unpack_from(payload)
            age = wall - (sec * 1_000_000_000 + nsec)
            if 0 <= age < _MAX_AGE_NS:
                return Datagram(data, addr, wall - age, mono - age)
    return Datagram(data, addr, wall, mono)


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
