"""rws_supervisor (a real process) against a controllable RWS server on 127.0.0.1.

Phases of one run: wrong password (401: one clear log line, slow retries, password never logged) →
password file fixed (recovers) → steady polling (one session, ≤ poll_hz requests/s, TestState on
every change) → controller restart (re-authenticates) → controller down (unreachable, capped
backoff) → back with its session pool full (503 session limit) → a slot frees → slow controller
(timeouts, backoff) → fast again.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import pytest

from loadcomp.protocols.rws_server import ControllerState, RwsServer, RwsServerConfig
from tests.services.cellproc import Cell, Watch

pytestmark = pytest.mark.slow
WRONG = "wrong-Pa55word"


def _controller() -> ControllerState:
    st = ControllerState()
    for name, lit in {"bTestRunning": "FALSE", "nDepth": "50", "nRate": "100", "nCount": "60",
                      "nStep": "0"}.items():
        st.set("T_ROB1", "CPRTest", name, lit)
    return st


def _diag(w: Watch, cell: Cell, pred: object, timeout: float = 5.0) -> Any:
    return w.wait_for(cell.key("diag", "rws_supervisor"), pred, timeout=timeout, new=True)


def test_supervisor_survives_a_difficult_controller(tmp_path: Path) -> None:
    pw = tmp_path / "rws-password"
    pw.write_text(WRONG + "\n")
    cell = Cell(tmp_path, robot={"rws_password_file": str(pw)},
                rws_supervisor={"poll_hz": 20, "timeout_s": 0.4, "backoff_base_s": 0.1,
                                "backoff_max_s": 0.8, "auth_retry_s": 0.5})
    port = cell.cfg.robot.rws_port
    state = _controller()
    server = RwsServer("127.0.0.1", port, state, RwsServerConfig()).start()
    servers = [server]
    tkey = cell.key("test", "state")
    try:
        w = cell.watch("diag/rws_supervisor", "test/state")
        cell.start("rws_supervisor")
        _diag(w, cell, lambda d: d.state == "auth-failed")
        time.sleep(1.5)
        failures = server.stats.auth_failures
        assert 1 <= failures <= 6  # retried every 0.5 s, not hammered
        assert server.stats.requests <= 2 * failures + 2 and server.stats.sessions == 0
        assert not any(s.reachable for s in w.msgs(tkey))

        pw.write_text("robotics\n")  # fixed: picked up at the next slow retry
        _diag(w, cell, lambda d: d.state == "ok", timeout=3)
        w.wait_for(tkey, lambda s: s.reachable and not s.running and s.depth_mm == 50)
        log = cell.log("rws_supervisor")
        assert log.count("RWS login refused") == 1 and "login accepted again" in log
        assert WRONG not in log and "robotics" not in log

        r0, t0 = server.stats.requests, time.monotonic()
        time.sleep(2.0)
        rate = (server.stats.requests - r0) / (time.monotonic() - t0)
        assert 5 < rate <= 22, rate  # one request per tick at 20 Hz, never more
        assert (server.stats.logins, server.stats.sessions) == (1, 1)

        state.set("T_ROB1", "CPRTest", "nDepth", "80")
        state.set("T_ROB1", "CPRTest", "bTestRunning", "TRUE")
        run = w.wait_for(tkey, lambda s: s.running, timeout=2, new=True)
        assert run.depth_mm == 80 and run.run_id.startswith("cell1-") and run.reachable
        state.set("T_ROB1", "CPRTest", "nStep", "3")  # a parameter: round-robin refresh
        w.wait_for(tkey, lambda s: s.step == 3, timeout=3)

        server.restart()  # controller restarted: cookies refused → one new login
        _diag(w, cell, lambda d: d.extra["rws_logins"] == 2 and d.state == "ok")
        assert server.stats.sessions == 1

        server.stop()  # controller down
        lost = w.wait_for(tkey, lambda s: not s.reachable, timeout=3, new=True)
        assert lost.running and lost.run_id == run.run_id  # last known values, flagged
        d = _diag(w, cell, lambda d: d.state == "unreachable" and d.extra["backoff_s"] == 0.8)
        assert "ConnectionError" in d.last_error

        full = RwsServer("127.0.0.1", port, state, RwsServerConfig(max_sessions=1))
        full.pool.open()  # somebody else holds the only session
        full.start()
        servers.append(full)
        _diag(w, cell, lambda d: d.state == "session-limit")
        assert full.stats.session_limit >= 1
        full.pool.clear()  # ... and logs out
        _diag(w, cell, lambda d: d.state == "ok")
        w.wait_for(tkey, lambda s: s.reachable and s.seq > lost.seq)
        assert (full.stats.logins, full.stats.sessions) == (2, 1)

        full.cfg.delay_s = 0.6  # slower than the supervisor's 0.4 s timeout
        _diag(w, cell, lambda d: d.state == "unreachable" and "Timeout" in d.last_error)
        r0 = full.stats.requests
        time.sleep(2.0)
        assert full.stats.requests - r0 <= 6  # backing off, not piling up requests
        full.cfg.delay_s = 0.0
        _diag(w, cell, lambda d: d.state == "ok", timeout=5)
        assert cell.stop("rws_supervisor") == 0
        assert full.stats.sessions == 0  # logged out at shutdown
    finally:
        cell.close()
        for s in servers:
            s.stop()
