"""RWS server (simulated controller) and client on 127.0.0.1: sessions, errors, both versions."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
import requests

from loadcomp.protocols.rws_client import (
    RwsAuthError,
    RwsClient,
    RwsError,
    RwsSessionLimit,
    RwsUnavailable,
)
from loadcomp.protocols.rws_server import ControllerState, RwsServer, RwsServerConfig
from tests.protocols.tlscert import self_signed

TASK, MODULE = "T_ROB1", "CPRTest"


def _state() -> ControllerState:
    st = ControllerState()
    st.set(TASK, MODULE, "bTestRunning", "TRUE")
    st.set(TASK, MODULE, "nDepth", "50")
    return st


@pytest.fixture
def server() -> Iterator[RwsServer]:
    s = RwsServer("127.0.0.1", 0, _state(), RwsServerConfig(max_sessions=2)).start()
    yield s
    s.stop()


def _client(s: RwsServer, password: str = "robotics", **kw: object) -> RwsClient:
    scheme = "https" if s.cfg.version == 2 else "http"
    return RwsClient(f"{scheme}://127.0.0.1:{s.port}", "Default User", password,
                     version=s.cfg.version, timeout_s=0.5, **kw)  # type: ignore[arg-type]


def test_one_session_for_many_reads_and_logout_frees_it(server: RwsServer) -> None:
    c = _client(server)
    for _ in range(20):
        assert c.read_symbol(TASK, MODULE, "bTestRunning") == "TRUE"
    assert c.read_symbol(TASK, None, "nDepth") == "50"  # task-global URL form
    assert c.execution_state() == "running" and c.controller_state() == "motoron"
    assert (server.stats.logins, server.stats.sessions, c.logins) == (1, 1, 1)
    assert c.requests_sent == 23 + 1  # one digest challenge round trip, then cookies only
    c.close()
    assert server.stats.sessions == 0


def test_unknown_symbol_is_an_error_not_a_value(server: RwsServer) -> None:
    c = _client(server)
    with pytest.raises(RwsError, match="HTTP 400.*not found"):
        c.read_symbol(TASK, MODULE, "nNope")
    c.close()


def test_wrong_password_is_401_and_never_in_the_message(server: RwsServer) -> None:
    c = _client(server, password="s3cret-wrong")
    with pytest.raises(RwsAuthError) as err:
        c.read_symbol(TASK, MODULE, "bTestRunning")
    assert "s3cret-wrong" not in str(err.value) and "401" in str(err.value)
    assert server.stats.auth_failures == 1 and server.stats.sessions == 0
    c.set_password("robotics")
    assert c.read_symbol(TASK, MODULE, "bTestRunning") == "TRUE"


def test_session_limit_is_the_controllers_503(server: RwsServer) -> None:
    a, b, c = _client(server), _client(server), _client(server)
    a.controller_state()
    b.controller_state()
    with pytest.raises(RwsSessionLimit, match="503"):
        c.controller_state()
    assert server.stats.session_limit == 1
    a.logout()
    assert c.controller_state() == "motoron"


def test_controller_restart_means_one_new_login(server: RwsServer) -> None:
    c = _client(server)
    c.controller_state()
    server.restart()  # sessions and nonces forgotten, connections cut
    assert c.controller_state() == "motoron"
    assert (c.logins, server.stats.logins, server.stats.sessions) == (2, 2, 1)


def test_slow_controller_times_out_as_unavailable(server: RwsServer) -> None:
    c = _client(server)
    c.controller_state()
    server.cfg.delay_s = 0.8  # > the client's 0.5 s timeout
    with pytest.raises(RwsUnavailable, match="Timeout"):
        c.controller_state()
    server.cfg.delay_s = 0.0
    assert c.controller_state() == "motoron"


def test_nothing_listening_is_unavailable() -> None:
    s = RwsServer("127.0.0.1", 0, _state(), RwsServerConfig())
    port = s.port
    s.httpd.server_close()
    c = RwsClient(f"http://127.0.0.1:{port}", "Default User", "robotics", timeout_s=0.5)
    with pytest.raises(RwsUnavailable, match="ConnectionError"):
        c.controller_state()


def test_rws2_https_basic_auth_and_its_url_forms(tmp_path: Path) -> None:
    cert, key = self_signed(tmp_path)
    s = RwsServer("127.0.0.1", 0, _state(), RwsServerConfig(version=2, tls=(cert, key))).start()
    try:
        c = _client(s, verify=str(cert))
        assert c.symbol_path(TASK, MODULE, "x") == "rw/rapid/symbol/RAPID/T_ROB1/CPRTest/x/data"
        assert c.read_symbol(TASK, MODULE, "nDepth") == "50"
        assert c.controller_state() == "motoron" and c.execution_state() == "running"
        assert s.stats.logins == 1
        r = requests.get(f"https://127.0.0.1:{s.port}/rw/panel/ctrl-state", verify=str(cert),
                         auth=("Default User", "robotics"),
                         headers={"Accept": "application/hal+json;v=2.0"}, timeout=2)
        assert r.headers["Content-Type"].startswith("application/hal+json")
        assert r.json()["state"][0]["ctrlstate"] == "motoron"
        with pytest.raises(RwsAuthError):
            _client(s, password="nope", verify=str(cert)).controller_state()
        with pytest.raises(RwsUnavailable, match="TLS"):  # system CAs do not know our cert
            _client(s, verify=True).controller_state()
        with pytest.raises(RwsUnavailable):  # plain HTTP against the HTTPS port
            RwsClient(f"http://127.0.0.1:{s.port}", "Default User", "robotics", version=2,
                      timeout_s=0.5).controller_state()
    finally:
        s.stop()
