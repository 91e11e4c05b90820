"""A pipeline on loopback with every port picked free now (benchmarks and tests)."""

from __future__ import annotations

import random
import socket
from pathlib import Path
from typing import Any

from loadcomp.runtime.config import default_pipeline_data

PORT_FLOOR = 10_000
"""The lowest port :func:`free_ports` picks (below: registered services' usual ports)."""
EPHEMERAL_RANGE = Path("/proc/sys/net/ipv4/ip_local_port_range")


def ephemeral_low() -> int:
    """The first port of the kernel's ephemeral range (Linux's default 32768 if unreadable)."""
    try:
        return int(EPHEMERAL_RANGE.read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return 32768


def free_ports(n: int, kind: int = socket.SOCK_STREAM, *,
               rng: random.Random | None = None) -> list[int]:
    """``n`` distinct ports free on 127.0.0.1 right now, drawn below the kernel's ephemeral range.

    A port the kernel hands out for ``bind(0)`` is an ephemeral one: until its server binds it,
    any process's outgoing connection or socket may take it (seen: robot_sim's RWS port taken
    while rws_supervisor was already polling it, ``Address already in use``). Below the range
    only an explicit bind can; each pick is checked bindable now. Where the range leaves no room
    (its start ≤ :data:`PORT_FLOOR` + 1000), the kernel's ``bind(0)`` as before. ``rng``: the
    draws (a fresh unseeded one by default)."""
    low = ephemeral_low()
    rng = rng if rng is not None else random.Random()
    ports: set[int] = set()
    while len(ports) < n:
        with socket.socket(socket.AF_INET, kind) as s:
            if low > PORT_FLOOR + 1000:
                port = rng.randrange(PORT_FLOOR, low)
                try:
                    s.bind(("127.0.0.1", port))
                except OSError:
                    continue  # in use: draw again
            else:
                s.bind(("127.0.0.1", 0))
            ports.add(int(s.getsockname()[1]))
    return sorted(ports)


def loopback_pipeline(directory: Path, base: dict[str, Any] | None = None) -> dict[str, Any]:
    """The default pipeline (or ``base``) with free ports and recordings under ``directory``."""
    cfg = base if base is not None else default_pipeline_data()
    zport, rws, http = free_ports(3)
    egm, rdt, ft_local = free_ports(3, socket.SOCK_DGRAM)
    cfg["zenoh"]["router_listen"] = [f"tcp/127.0.0.1:{zport}"]
    cfg["zenoh"]["connect"] = [f"tcp/127.0.0.1:{zport}"]
    cfg["robot"]["rws_port"] = rws
    cfg["netft"]["http_port"] = http
    cfg["netft"]["rdt_port"] = rdt
    cfg["egm_ingest"]["port"] = egm
    cfg["netft_ingest"]["local_port"] = ft_local
    cfg["recorder"]["directory"] = str(directory / "recordings")
    return cfg
