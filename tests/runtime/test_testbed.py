"""Free ports for a loopback pipeline: out of the kernel's ephemeral range, bindable, distinct."""

from __future__ import annotations

import random
import socket
from typing import Any

import pytest

from loadcomp.runtime import testbed
from loadcomp.runtime.testbed import PORT_FLOOR, ephemeral_low, free_ports


@pytest.mark.parametrize("kind", [socket.SOCK_STREAM, socket.SOCK_DGRAM])
def test_free_ports_lie_below_the_ephemeral_range_and_can_be_bound(kind: int) -> None:
    """No outgoing connection of any process can take them before their server binds them."""
    ports = free_ports(20, kind)
    assert len(set(ports)) == 20
    assert all(PORT_FLOOR <= p < ephemeral_low() for p in ports), ports
    for p in ports:
        with socket.socket(socket.AF_INET, kind) as s:
            s.bind(("127.0.0.1", p))


def test_a_port_in_use_is_never_picked() -> None:
    class Draws(random.Random):  # the first two draws hit the held port
        def __init__(self) -> None:
            super().__init__()
            self.draws = iter([PORT_FLOOR, PORT_FLOOR, PORT_FLOOR + 1])

        def randrange(self, *_: Any, **__: Any) -> int:
            return next(self.draws)

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as held:
        held.bind(("127.0.0.1", PORT_FLOOR))
        held.listen()
        assert free_ports(1, rng=Draws()) == [PORT_FLOOR + 1]


def test_without_room_below_the_range_the_kernel_picks(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(testbed, "ephemeral_low", lambda: 1024)
    (port,) = free_ports(1)
    low, high = (int(x) for x in testbed.EPHEMERAL_RANGE.read_text().split())
    assert low <= port <= high  # bind(0): the kernel's own choice
