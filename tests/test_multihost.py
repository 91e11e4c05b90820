"""A split deployment: ingest on the "cell PC", estimation and recording on another host.

Two network namespaces joined by a veth pair stand in for the two hosts (10.231.<n>.1 and .2, a
private link made by this test and removed afterwards). Host A runs the simulators, the three ingest
services and the RWS supervisor; host B runs the Zenoh router, estimator, compensator and recorder.
The recording on B must hold every sample the ingest services on A published.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml

from tests.helpers import pipeline_dict, start_run, wait_up
from tests.live_runs import SHORT_SIM
from tests.mcap_check import decode_with_embedded_schemas

pytestmark = pytest.mark.skipif(
    os.geteuid() != 0 or shutil.which("ip") is None,
    reason="needs root and iproute2 to create network namespaces",
)


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True)


@pytest.fixture
def two_hosts() -> Iterator[tuple[str, str, str, str]]:
    tag = f"{os.getpid() % 10000}"
    a, b = f"lcA{tag}", f"lcB{tag}"
    net = f"10.231.{os.getpid() % 250}"
    addr_a, addr_b = f"{net}.1", f"{net}.2"
    _ip("netns", "add", a)
    _ip("netns", "add", b)
    try:
        _ip("link", "add", f"va{tag}", "type", "veth", "peer", "name", f"vb{tag}")
        _ip("link", "set", f"va{tag}", "netns", a)
        _ip("link", "set", f"vb{tag}", "netns", b)
        _ip("-n", a, "addr", "add", f"{addr_a}/24", "dev", f"va{tag}")
        _ip("-n", b, "addr", "add", f"{addr_b}/24", "dev", f"vb{tag}")
        for ns, dev in ((a, f"va{tag}"), (b, f"vb{tag}")):
            _ip("-n", ns, "link", "set", "lo", "up")
            _ip("-n", ns, "link", "set", dev, "up")
        yield a, b, addr_a, addr_b
    finally:
        subprocess.run(["ip", "netns", "del", a], capture_output=True)
        subprocess.run(["ip", "netns", "del", b], capture_output=True)


def _run_in(
    ns: str, cfg: Path, out: Path, duration: float, services: list[str]
) -> subprocess.Popen[str]:
    only = [arg for s in services for arg in ("--only", s)]
    return start_run(cfg, out, duration, *only, prefix=("ip", "netns", "exec", ns))


def test_split_deployment_records_everything(
    tmp_path: Path, two_hosts: tuple[str, str, str, str]
) -> None:
    ns_a, ns_b, _addr_a, addr_b = two_hosts
    endpoint = f"tcp/{addr_b}:7447"
    base = pipeline_dict(tmp_path, sim=SHORT_SIM)
    base["zenoh"] = {"mode": "client", "router_listen": [endpoint], "connect": [endpoint]}
    cfg = tmp_path / "split.yaml"
    cfg.write_text(yaml.safe_dump(base))
    out = tmp_path / "split.mcap"

    host_b = _run_in(ns_b, cfg, out, 60, ["router", "estimator", "compensator", "recorder"])
    try:
        wait_up(host_b)
        host_a = _run_in(
            ns_a,
            cfg,
            tmp_path / "unused.mcap",
            8,
            ["robot_sim", "netft_sim", "egm_ingest", "netft_ingest", "rws_supervisor"],
        )
        _, err_a = host_a.communicate(timeout=120)
        assert host_a.returncode == 0, err_a
        host_b.terminate()  # like Ctrl-C on host B
        _, err_b = host_b.communicate(timeout=60)
        assert host_b.returncode == 0, err_b
    finally:
        host_b.kill()
    rec = decode_with_embedded_schemas(out)
    egm = rec["cell1/diag/egm_ingest"][-1][2]
    ft = rec["cell1/diag/netft_ingest"][-1][2]
    assert egm.published > 1000 and ft.published > 4000
    assert len(rec["cell1/robot/pose"]) == egm.published
    assert len(rec["cell1/ft/wrench"]) == ft.published
    assert len(rec["cell1/force/diff"]) > 0.95 * ft.published
