"""`loadcomp run` supervision: liveliness-based health, restart with backoff, --only, services."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader

from tests.helpers import ROOT, loadcomp, service_child, start_run, wait_up, write_pipeline
from tests.live_runs import SHORT_SIM, KilledRun
from tests.mcap_check import decode_with_embedded_schemas


def test_a_killed_service_is_restarted_and_the_restart_is_recorded(tmp_path: Path) -> None:
    cfg = write_pipeline(tmp_path, sim=SHORT_SIM)
    out = tmp_path / "restart.mcap"
    proc = start_run(cfg, out, 9.0)
    try:
        wait_up(proc)
        victim = service_child(proc, "estimator")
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
    assert "robot/pose" in out and "peak/<estimator>" in out


def test_only_without_a_recorder_says_nothing_is_recorded(tmp_path: Path) -> None:
    cfg = write_pipeline(tmp_path, sim=SHORT_SIM)
    out = tmp_path / "none.mcap"
    proc = start_run(cfg, out, 2.0, "--only", "router", "--only", "robot_sim")
    _, err = proc.communicate(timeout=90)
    assert proc.returncode == 0, err
    assert "all services up: router, robot_sim; nothing is" in err and "(no recorder among" in err
    assert "recording" not in err and "nothing recorded (no recorder among" in err
    assert not out.exists()


def test_a_restarted_recorder_names_its_file_and_starts_it_with_the_state(
        recorder_killed_run: KilledRun) -> None:
    """SIGKILL the recorder while the test runs: the launcher restarts it and names both files;
    the new recorder logs the file it really writes, which starts with the current TestState and
    the simulators' epoch at their original times (latched topics), each once."""
    run = recorder_killed_run
    out, second, err = run.out, run.continuation, run.err
    assert run.returncode in (0, 1), err  # the killed child's exit code is reported
    assert "recorder restarted (restart 1)" in err
    assert f"recording: {out} (unfinished: `loadcomp recover {out}`)" in err  # killed: no footer
    assert f"recording: {second}\n" in err
    ups = [line for line in (out.with_suffix(".logs") / "recorder.log").read_text().splitlines()
           if "recorder up: session file" in line]
    assert len(ups) == 2 and ups[0].endswith(str(out)) and ups[1].endswith(str(second)), ups

    first = decode_with_embedded_schemas(run.recovered.output)
    new = decode_with_embedded_schemas(second)
    epoch = [(lt, m.SerializeToString()) for lt, _, m in first["cell1/sim/epoch"]]
    assert len(epoch) == 1
    assert [(lt, m.SerializeToString()) for lt, _, m in new["cell1/sim/epoch"]] == epoch
    states = new["cell1/test/state"]
    t_up = min(m.source_time_ns for _, _, m in new["cell1/diag/recorder"])  # the new recorder's
    assert states[0][0] < t_up and states[0][2].running  # the state as of the restart
    assert len({m.seq for _, _, m in states}) == len(states)  # each state once


REAL_CELL: dict[str, Any] = {
    "services": {"robot_sim": {"enabled": False}, "netft_sim": {"enabled": False}},
    "compensator": {"calibration": None, "gain": 1.0, "compliance_table": None},  # uncalibrated
}


def test_a_real_cell_without_calibration_or_password_does_not_start(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("LOADCOMP_RWS_PASSWORD", raising=False)
    cfg = write_pipeline(tmp_path, **REAL_CELL)
    proc = loadcomp("run", "--config", str(cfg), "--duration", "1", "--quiet", "--output",
                    str(tmp_path / "x.mcap"), check=False)
    assert proc.returncode == 2, proc.stderr
    text = " ".join(proc.stderr.split())
    assert "refusing to start" in text and "uncalibrated on a real cell (robot, netft)" in text
    assert "--uncalibrated" in text and "no RWS password for 'Default User'" in text
    assert not (tmp_path / "x.logs").exists() and not (tmp_path / "recordings").exists()


def test_an_uncalibrated_real_cell_runs_when_told_and_says_so(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """`--uncalibrated` on a real cell (here: no devices behind its loopback addresses): the
    warning is in the launcher's log, its recorded diag, the recorded log and the metadata."""
    monkeypatch.setenv("LOADCOMP_RWS_PASSWORD", "Cell-pa55word")
    cfg = write_pipeline(tmp_path, **REAL_CELL)
    out = tmp_path / "uncal.mcap"
    proc = start_run(cfg, out, 3.0, "--uncalibrated")
    _, err = proc.communicate(timeout=90)
    assert proc.returncode == 0, err
    text = " ".join(err.split())
    assert "WARNING: UNCALIBRATED compensator on a real cell (--uncalibrated)" in text
    with open(out, "rb") as f:
        meta = {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}
    assert meta["calibration"]["status"] == "uncalibrated"
    assert meta["calibration"]["allowed_by"] == "--uncalibrated"
    assert meta["calibration"]["real_devices"] == "robot,netft"
    rec = decode_with_embedded_schemas(out)
    assert any("UNCALIBRATED" in m.message for _, _, m in rec["cell1/log/recorder"])
    states = {m.state for _, _, m in rec["cell1/diag/launcher"]}
    assert states == {"uncalibrated"}
    logs = "".join(p.read_text() for p in (tmp_path / "uncal.logs").glob("*.log"))
    assert "password from environment variable LOADCOMP_RWS_PASSWORD" in logs
    assert "Cell-pa55word" not in logs and b"Cell-pa55word" not in out.read_bytes()
