"""RWS 2.0 selected in pipeline.yaml: robot_sim serves HTTPS (self-signed, made now), the supervisor
verifies it with the configured CA file and polls with basic auth behind the same interface."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.protocols.tlscert import self_signed
from tests.services.cellproc import Cell

pytestmark = pytest.mark.slow


def test_rws2_over_https_with_a_configured_ca(tmp_path: Path) -> None:
    cert, key = self_signed(tmp_path)
    cell = Cell(tmp_path, robot={"rws_version": 2, "rws_ca_file": str(cert)},
                robot_sim={"rws_tls_cert": str(cert), "rws_tls_key": str(key)},
                sim={"idle_before_s": 0.5, "procedure": [{"depth_mm": 50, "rate_cpm": 120,
                                                          "count": 2}]})
    try:
        w = cell.watch("test/state", "diag/*")
        cell.start("robot_sim")
        cell.start("rws_supervisor")
        states = cell.key("test", "state")
        run = w.wait_for(states, lambda s: s.running and s.step == 0, timeout=10)
        assert run.reachable and run.depth_mm == 50 and run.rate_cpm == 120 and run.count == 2
        assert run.ctrl_state == "motoron" and run.exec_state == "running"
        end = w.wait_for(states, lambda s: s.run_id == run.run_id and not s.running, timeout=10)
        assert end.reachable
        sim = w.wait_for(cell.key("diag", "robot_sim"), lambda d: d.extra["rws_logins"] >= 1)
        assert sim.extra["rws_logins"] == 1 and sim.extra["rws_auth_failures"] == 0
        assert "https://" in cell.log("robot_sim")
    finally:
        cell.close()
