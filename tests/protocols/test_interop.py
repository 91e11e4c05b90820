"""Third-party clients from PyPI against our simulators on 127.0.0.1 (real processes, real sockets).

- abb-robot-client's EGM receiver (own process: its generated egm.proto cannot share our
  descriptor pool) decodes robot_sim's EgmRobot stream: positions, planned pose, joints and
  sequence numbers across the 32-bit wrap equal the simulated cell's, bit for bit;
- abb-robot-client's RWS client reads the RAPID variables (task-global URL form), the execution and
  controller state over digest auth, is refused with a wrong password, and logs out;
- pynetft reads netft_sim: calibration from netftapi2.xml, forces in newtons equal to what our
  netft_ingest core computes from the same records and to the simulated counts / cpf, bias, stop.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from pynetft import Client, Config, ForceUnit, TorqueUnit

from loadcomp.protocols.ingest import RdtIngestCore
from loadcomp.protocols.netft_xml import parse_netftapi2
from loadcomp.protocols.rdt import pack_record
from loadcomp.sim import CellModel, cell_params
from services.netft_ingest import fetch_page
from tests.helpers import ROOT
from tests.services.cellproc import Cell

pytestmark = pytest.mark.slow
START = 2**32 - 150


def test_abb_robot_client_egm_and_rws_against_robot_sim(tmp_path: Path) -> None:
    from abb_robot_client.rws import RWS, ABBException

    cell = Cell(tmp_path, robot_sim={"start_seqno": START})
    probe = subprocess.Popen(
        [sys.executable, "-m", "tests.protocols.abb_egm_probe", str(cell.cfg.egm_ingest.port),
         "300", "30"], stdout=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        assert probe.stdout is not None
        bound = json.loads(probe.stdout.readline())["bound"]
        assert bound[0] == "127.0.0.1"
        watch = cell.watch("diag/robot_sim")
        cell.start("robot_sim")
        out, _ = probe.communicate(timeout=60)
        lines = [json.loads(line) for line in out.splitlines()]
        assert lines[-1] == {"done": 300}
        msgs = lines[:-1]

        seqs = [m["seqno"] for m in msgs]
        assert all((b - a) % 2**32 == 1 for a, b in zip(seqs, seqs[1:], strict=False))
        assert 2**32 - 1 in seqs and 0 in seqs  # crossed the wrap like a controller
        ks = [(s - START) % 2**32 for s in seqs]
        cp = cell_params(cell.cfg)  # the cell's EGM cycle (a real IRC5's 4.032 ms)
        arr = CellModel(cp).egm_arrays(duration_s=(max(ks) + 2) * cp.egm_period_s)
        for k, m in zip(ks, msgs, strict=True):
            assert m["pos"] == [arr.x_mm[k], arr.y_mm[k], arr.z_mm[k]]
            assert m["planned_pos"][2] == arr.planned_z_mm[k]
            assert m["joints"] == list(arr.joints_deg[k]) == m["planned_joints"]
            assert m["quat"] == [0.0, 0.0, 1.0, 0.0] and m["mtype"] == 2
            assert m["motors_on"] and m["rapid_running"] and m["move_index"] == k
        dt = np.diff([m["time_us"] for m in msgs])
        assert 3000 < np.median(dt) < 5000  # the 4 ms EGM cycle, in the feedback time

        rws = RWS(f"http://127.0.0.1:{cell.cfg.robot.rws_port}", "Default User", "robotics")
        assert rws.get_rapid_variable("bTestRunning", "T_ROB1") == "FALSE"  # still idle
        assert rws.get_rapid_variable("nCount") == "0"
        exec_state = rws.get_execution_state()
        assert (exec_state.ctrlexecstate, exec_state.cycle) == ("running", "forever")
        assert rws.get_controller_state() == "motoron"
        rws.logout()
        with pytest.raises(ABBException, match="Unauthorized"):
            RWS(f"http://127.0.0.1:{cell.cfg.robot.rws_port}", "Default User",
                "wrong").get_controller_state()
        t = time.monotonic()
        d = watch.wait_for(cell.key("diag", "robot_sim"),
                           lambda m: m.extra.get("rws_auth_failures") == 1, timeout=5)
        assert d.extra["rws_logins"] == 1 and d.extra["rws_sessions"] == 0, time.monotonic() - t
    finally:
        probe.kill()
        cell.close()


def test_pynetft_reads_the_same_newtons_as_netft_ingest(tmp_path: Path) -> None:
    cell = Cell(tmp_path)
    try:
        watch = cell.watch("diag/netft_sim")
        cell.start("netft_sim")
        box = cell.cfg.netft
        client = Client(Config(sensor_host="127.0.0.1", rdt_port=box.rdt_port,
                               http_port=box.http_port))
        client.start()
        samples = []
        for s in client.samples(timeout=3.0):
            samples.append(s)
            if len(samples) == 300:
                break
        health = client.health()
        assert health.sensor_configuration is not None
        cal_seen = health.sensor_configuration.calibration
        assert (cal_seen.force_unit, cal_seen.torque_unit) == (ForceUnit.NEWTON,
                                                               TorqueUnit.NEWTON_METER)
        assert health.lost_count == 0 and health.malformed_count == 0

        cal = parse_netftapi2(fetch_page(f"http://127.0.0.1:{box.http_port}/netftapi2.xml"))
        assert cal_seen.counts_per_force_unit == cal.counts_per_force
        core = RdtIngestCore(cal, "fz", -1)
        core.restarted()
        p = cell_params(cell.cfg)
        j = [s.ft_sequence * int(p.rdt_rate_hz) // 7000 for s in samples]
        assert all(s.ft_sequence * int(p.rdt_rate_hz) % 7000 == 0 for s in samples)
        truth = CellModel(p).ft_arrays(duration_s=(max(j) + 2) / p.rdt_rate_hz)
        for s, jj in zip(samples, j, strict=True):
            assert list(s.raw_wrench) == list(truth.counts[jj])  # the simulated counts
            (w,) = core.on_datagram(pack_record(s.rdt_sequence, s.ft_sequence, s.status,
                                                s.raw_wrench), "127.0.0.1", 0, 0)
            assert (w.fx_n, w.fy_n, w.fz_n) == pytest.approx(s.force, rel=1e-12, abs=1e-12)
            assert (w.tx_nm, w.ty_nm, w.tz_nm) == pytest.approx(s.torque, rel=1e-12, abs=1e-12)
            assert w.fz_n == pytest.approx(truth.counts[jj][2] / p.counts_per_force, rel=1e-12)
        hang = p.tool_mass_kg * 9.80665 * (1 + p.ft_gain_error)  # the tool in free air, raw +Fz
        assert hang - 3 < samples[-1].force[2] < hang + 3

        client.bias()
        after: list[float] = []
        before = 0  # records sent before the box took the command (UDP: in flight, queued)
        for s in client.samples(timeout=3.0):
            if not after and abs(s.force[2]) > 3.0:
                before += 1
                continue
            after.append(s.force[2])
            if len(after) == 50:
                break
        assert before < int(p.rdt_rate_hz)  # the bias took effect within a second of records
        assert len(after) == 50 and abs(float(np.mean(after))) < 1.0  # zeroed at the reading
        client.stop()
        d = watch.wait_for(cell.key("diag", "netft_sim"),
                           lambda m: m.extra.get("bias_commands", 0) >= 1, timeout=5)
        assert d.malformed == 0
        watch.wait_for(cell.key("diag", "netft_sim"), lambda m: m.extra.get("streaming") == 0
                       and m.extra.get("stop_commands", 0) >= 1 and m.seq > d.seq, timeout=5)
    finally:
        cell.close()
