"""`loadcomp run`s that several test packages examine, each run once per test session.

A live run costs 15–40 s on this 2-core machine (ten processes start, the simulated session runs
in real time, everything stops in order), so the tests that look at the same kind of run from
different sides — the recording, the launcher's supervision, the catalog — share it instead of
each starting its own:

- :func:`default_run`: the default pipeline on a short session (10 compressions at 120 cpm);
- :func:`split_run`: one file per run (``recorder.split_runs``), estimation off;
- :func:`recorder_killed_run`: the recorder SIGKILLed in the middle of the test; the launcher
  restarts it and the run goes on in a second file.

The fixtures only run and collect (the killed run's damaged file recovered once, beside the
recordings folder); every assertion is in the tests that take them, and none of those tests
writes into a run's folder except through ``loadcomp`` commands that leave the run as it is.
"""

from __future__ import annotations

import os
import signal
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from loadcomp.recording.recover import RecoverReport, recover
from loadcomp.runtime.config import load_config
from loadcomp.sim import CellModel, cell_params
from tests.helpers import service_child, start_run, wait_up, write_pipeline
from tests.mcap_check import decode_with_embedded_schemas

SHORT_SIM: dict[str, Any] = {
    "idle_before_s": 2.0,
    "idle_after_s": 1.0,
    "procedure": [{"depth_mm": 50, "rate_cpm": 120, "count": 10}],
}
# estimation and compensation are not what the recording tests are about: off (less CPU on 2 cores)
ONLY_RECORDING: dict[str, Any] = {"estimator": {"enabled": False},
                                  "compensator": {"enabled": False}}


@dataclass
class LiveRun:
    """A finished `loadcomp run`: its folder, pipeline file, session file and what it said."""

    tmp: Path
    cfg: Path
    out: Path
    returncode: int
    err: str

    def decoded(self) -> dict[str, list[Any]]:
        """The session file decoded with its embedded schemas (topic → (log, publish, msg));
        not kept here: a session-long fixture would hold every message for the whole suite."""
        return decode_with_embedded_schemas(self.out)


@dataclass
class KilledRun(LiveRun):
    """A run whose recorder was SIGKILLed mid-test: the damaged first file, the continuation."""

    size_at_kill: int
    recovered: RecoverReport

    @property
    def continuation(self) -> Path:
        return self.out.with_name(f"{self.out.stem}.1.mcap")


def _finished(tmp: Path, cfg: Path, out: Path, duration: float) -> LiveRun:
    proc = start_run(cfg, out, duration)
    _, err = proc.communicate(timeout=180)
    return LiveRun(tmp, cfg, out, proc.returncode, err)


@pytest.fixture(scope="session")
def default_run(tmp_path_factory: pytest.TempPathFactory) -> LiveRun:
    tmp = tmp_path_factory.mktemp("default-run")
    cfg = write_pipeline(tmp, sim=SHORT_SIM)
    return _finished(tmp, cfg, tmp / "run.mcap", 12)


@pytest.fixture(scope="session")
def split_run(tmp_path_factory: pytest.TempPathFactory) -> LiveRun:
    tmp = tmp_path_factory.mktemp("split-run")
    sim = {**SHORT_SIM, "procedure": [{"depth_mm": 50, "rate_cpm": 120, "count": 8}]}
    cfg = write_pipeline(tmp, sim=sim, services=ONLY_RECORDING,
                         recorder={"split_runs": True, "flush_s": 0.5})
    return _finished(tmp, cfg, tmp / "rec" / "session.mcap", 12)


@pytest.fixture(scope="session")
def recorder_killed_run(tmp_path_factory: pytest.TempPathFactory) -> KilledRun:
    """24 compressions (12 s); the recorder is killed 4 s after the RAPID test flag rises (past
    the approach: the state holds still until the test ends), so the restarted recorder (a few
    seconds on a loaded machine) comes up while the test still runs."""
    tmp = tmp_path_factory.mktemp("recorder-killed")
    sim = {**SHORT_SIM, "procedure": [{"depth_mm": 50, "rate_cpm": 120, "count": 24}]}
    path = write_pipeline(tmp, sim=sim, services=ONLY_RECORDING, recorder={"flush_s": 0.5})
    out = tmp / "recordings" / "session.mcap"
    proc = start_run(path, out, CellModel(cell_params(load_config(path))).timeline_s + 4.0)
    try:
        wait_up(proc)
        rws_log = tmp / "recordings" / "session.logs" / "rws_supervisor.log"
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and not (
                rws_log.exists() and "test running" in rws_log.read_text()):
            time.sleep(0.1)
        time.sleep(4.0)
        size_at_kill = out.stat().st_size
        os.kill(service_child(proc, "recorder").pid, signal.SIGKILL)
        _, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    report = recover(out, tmp / "recovered.mcap")
    return KilledRun(tmp, path, out, proc.returncode, err, size_at_kill, report)
