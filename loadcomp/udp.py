"""Small UDP helpers shared by the simulators and the ingest services."""

from __future__ import annotations

import socket


def bind_udp(host: str, port: int, *, timeout_s: float | None = 0.01, rcvbuf: int = 4 << 20) -> socket.socket:
    """A bound UDP socket with a large receive buffer (a backlog beats a loss)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
    s.bind((host, port))
    s.settimeout(timeout_s)
    return s
