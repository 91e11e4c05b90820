"""`loadcomp run` supervision: liveliness-based health, restart with backoff, --only, services."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import psutil

from tests.helpers import ROOT, loadcomp, start_run, wait_up, write_pipeline
from tests.mcap_check import decode_with_embedded_schemas
from tests.test_end_to_end import SHORT_SIM


def _child(proc: subprocess.Popen[str], service: str) -> psutil.Process:
    for c in psutil.Process(proc.pid).children(recursive=True):
        if f"services.{service}" in " ".join(c.cmdline()):
            return c
    raise AssertionError(f"no {service} child")


def test_a_killed_service_is_restarted_and_the_restart_is_recorded(tmp_path: Path) -> None:
    cfg = write_pipeline(tmp_path, sim=SHORT_SIM)
    out = tmp_path / "restart.mcap"
    proc = start_run(cfg, out, 9.0)
    try:
        wait_up(proc)
        victim = _child(proc, "estimator")
        t_kill = time.time_ns()
        os.kill(victim.pid, signal.SIGKILL)
        _, err = proc.communicate(timeout=90)
    finally:
        proc.kill()
    assert proc.returncode == 0, err
    assert "estimator restarted (restart 1)" in err
    rec = decode_with_embedded_schemas(out)
    launcher = [m for _, _, m in rec["cell1/diag/launcher"]]
    assert max(m.extra.get("restarts.estimator", 0) for m in launcher) == 1
    assert any(m.extra.get("alive.estimator") == 0.0 for m in launcher)  # the token vanished
    after = [m for lt, _, m in rec["cell1/estimate/diff"] if lt > t_kill + 1_000_000_000]
    assert len(after) > 100, "estimates did not resume after the restart"


def test_only_runs_the_named_services(tmp_path: Path) -> None:
    cfg = write_pipeline(tmp_path, sim=SHORT_SIM)
    out = tmp_path / "only.mcap"
    proc = start_run(
        cfg,
        out,
        3.0,
        "--only",
        "router",
        "--only",
        "robot_sim",
        "--only",
        "egm_ingest",
        "--only",
        "recorder",
    )
    _, err = proc.communicate(timeout=90)
    assert proc.returncode == 0, err
    topics = set(decode_with_embedded_schemas(out))
    assert "cell1/robot/pose" in topics and "cell1/sim/truth" in topics
    assert not any(t.startswith(("cell1/ft/", "cell1/force/", "cell1/diag/netft")) for t in topics)


def test_only_rejects_unknown_services() -> None:
    proc = loadcomp("run", "--only", "robot_simulator", "--quiet", check=False)
    assert proc.returncode == 2 and "robot_simulator" in proc.stderr


def test_services_lists_inputs_and_outputs() -> None:
    out = loadcomp("services", "--config", str(ROOT / "pipeline.yaml")).stdout
    for name in ("egm_ingest", "compensator", "recorder"):
        assert name in out
    assert "robot/pose" in out and "force/<estimator>" in out
