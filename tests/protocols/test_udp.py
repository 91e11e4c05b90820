"""udp.receive: each datagram carries its kernel arrival time, not the time it was read."""

from __future__ import annotations

import socket
import time

from loadcomp.protocols.udp import bind_udp, receive


def test_arrival_time_is_when_the_datagram_came_not_when_it_was_read() -> None:
    rx = bind_udp("127.0.0.1", 0, timeout_s=1.0)
    with rx, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
        sent_wall, sent_mono = time.time_ns(), time.monotonic_ns()
        tx.sendto(b"one", rx.getsockname())
        tx.sendto(b"two", rx.getsockname())
        time.sleep(0.2)  # the reader is late (a stall, a backlog)
        read_mono = time.monotonic_ns()
        a, b = receive(rx), receive(rx)
    assert (a.data, b.data, a.source[0]) == (b"one", b"two", "127.0.0.1")
    for dg in (a, b):
        assert 0 <= dg.mono_ns - sent_mono < 100_000_000  # stamped on arrival: well before...
        assert read_mono - dg.mono_ns > 150_000_000  # ...it was read
        assert abs((dg.wall_ns - sent_wall) - (dg.mono_ns - sent_mono)) < 5_000_000
    assert a.mono_ns <= b.mono_ns
