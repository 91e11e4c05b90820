"""Shared test helpers: free ports, a pipeline file on loopback, running the CLI as a subprocess."""

from __future__ import annotations

import socket
import subprocess
import sys
from pathlib import Path
from typing import Any

import psutil
import yaml

from loadcomp.runtime.testbed import free_ports, loopback_pipeline

ROOT = Path(__file__).resolve().parents[1]


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    return free_ports(1, kind)[0]


def pipeline_dict(tmp: Path, **overrides: Any) -> dict[str, Any]:
    """The default pipeline with every port picked free now and recordings under ``tmp``."""
    base = loopback_pipeline(tmp)
    # the simulated box shares this machine with the test and the pipeline: on a loaded 2-core
    # machine it is held up ≈ 100 ms now and then (a real box is not), which at the default
    # 100 ms made netft_ingest re-send start and the RDT sequence restart in the middle of a test
    base.setdefault("netft_ingest", {}).setdefault("restart_after_ms", 400.0)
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


def loadcomp(
    *args: str, timeout: float = 120, check: bool = True
) -> subprocess.CompletedProcess[str]:
    proc = subprocess.run(
        [sys.executable, "-m", "loadcomp.commands.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
    )
    if check and proc.returncode != 0:
        raise AssertionError(
            f"loadcomp {' '.join(args)} failed ({proc.returncode}):\n{proc.stderr}"
        )
    return proc


def start_run(
    cfg: Path, out: Path, duration: float, *extra: str, prefix: tuple[str, ...] = ()
) -> subprocess.Popen[str]:
    """`loadcomp run --quiet` in the background (``prefix``: e.g. ``ip netns exec NS``)."""
    argv = [
        *prefix,
        sys.executable,
        "-m",
        "loadcomp.commands.cli",
        "run",
        "--config",
        str(cfg),
        "--duration",
        str(duration),
        "--quiet",
        "--output",
        str(out),
        *extra,
    ]
    return subprocess.Popen(
        argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT
    )


def service_child(proc: subprocess.Popen[str], service: str) -> psutil.Process:
    """The process of ``service`` among a `loadcomp run`'s children."""
    for c in psutil.Process(proc.pid).children(recursive=True):
        if f"services.{service}" in " ".join(c.cmdline()):
            return c
    raise AssertionError(f"no {service} child")


def wait_up(proc: subprocess.Popen[str]) -> None:
    """Block until the launcher says every service is up (its stderr line)."""
    assert proc.stderr is not None
    for line in proc.stderr:
        if "all services up" in line:
            return
    raise AssertionError("the run never came up")


def killed_logs(log_dir: Path, launcher: str) -> str:
    """The end of the log of each service the launcher had to kill (its threads' stacks, dumped
    on SIGUSR1 before the kill): what an assertion on a run's exit code should show."""
    launcher = " ".join(launcher.split())  # the console wraps its lines
    return "".join(f"\n--- {p.name} ---\n{p.read_text()[-4000:]}"
                   for p in sorted(log_dir.glob("*.log"))
                   if f"{p.stem} did not stop" in launcher)
