"""Shared test helpers: free ports, a pipeline file on loopback, running the CLI as a subprocess."""

from __future__ import annotations

import socket
import subprocess
import sys
from pathlib import Path
from typing import Any

import yaml

ROOT = Path(__file__).resolve().parents[1]


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def free_ports(n: int, kind: int = socket.SOCK_STREAM) -> list[int]:
    ports: set[int] = set()
    while len(ports) < n:
        ports.add(free_port(kind))
    return sorted(ports)


def pipeline_dict(tmp: Path, **overrides: Any) -> dict[str, Any]:
    """The default pipeline with every port picked free now and recordings under ``tmp``."""
    base = yaml.safe_load((ROOT / "pipeline.yaml").read_text())
    zport, rws, http = free_ports(3)
    egm, rdt, ft_local = free_ports(3, socket.SOCK_DGRAM)
    base["zenoh"]["router_listen"] = [f"tcp/127.0.0.1:{zport}"]
    base["zenoh"]["connect"] = [f"tcp/127.0.0.1:{zport}"]
    base["robot"]["rws_port"] = rws
    base["netft"]["http_port"] = http
    base["netft"]["rdt_port"] = rdt
    base["egm_ingest"]["port"] = egm
    base["netft_ingest"]["local_port"] = ft_local
    base["recorder"]["directory"] = str(tmp / "recordings")
    for key, value in overrides.items():
        if isinstance(value, dict) and isinstance(base.get(key), dict):
            base[key].update(value)
        else:
            base[key] = value
    return base


def write_pipeline(tmp: Path, **overrides: Any) -> Path:
    path = tmp / "pipeline.yaml"
    path.write_text(yaml.safe_dump(pipeline_dict(tmp, **overrides)))
    return path


def loadcomp(*args: str, timeout: float = 120, check: bool = True) -> subprocess.CompletedProcess[str]:
    proc = subprocess.run(
        [sys.executable, "-m", "loadcomp.cli", *args],
        capture_output=True, text=True, timeout=timeout, cwd=ROOT,
    )
    if check and proc.returncode != 0:
        raise AssertionError(f"loadcomp {' '.join(args)} failed ({proc.returncode}):\n{proc.stderr}")
    return proc
