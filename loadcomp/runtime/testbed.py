"""A pipeline on loopback with every port picked free now (benchmarks and tests)."""

from __future__ import annotations

import socket
from pathlib import Path
from typing import Any

from loadcomp.runtime.config import default_pipeline_data


def free_ports(n: int, kind: int = socket.SOCK_STREAM) -> list[int]:
    """``n`` distinct ports the kernel says are free on 127.0.0.1 right now."""
    ports: set[int] = set()
    while len(ports) < n:
        with socket.socket(socket.AF_INET, kind) as s:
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
