"""egm_ingest and rws_supervisor against robot_sim as real processes: loss, crash, restart, garbage.

One run covers: EGM seqnos crossing 2^32; 5 % of the datagrams dropped on purpose (seeded) — the
ingest's gaps are exactly the dropped sequence numbers; robot_sim killed (SIGKILL) mid-run — the
stream goes stale (event + diag), rws_supervisor reports the controller unreachable; robot_sim
restarted on the same timeline — ingest resumes within 1 s, the outage is one gap, supervision
re-authenticates; garbage and foreign datagrams are counted; the recording holds all of it.
"""

from __future__ import annotations

import socket
import time
from pathlib import Path

import pytest

from loadcomp.protocols.egm import cycle_tm_ms
from loadcomp.protocols.udp import drop_decision
from loadcomp.sim import cell_params
from loadcomp.sim.controller import TM_AT_CYCLE_0_MS
from tests.mcap_check import decode_with_embedded_schemas
from tests.services.cellproc import Cell

pytestmark = pytest.mark.slow
START = 2**32 - 600
SEED = 7


def _k(seq: int) -> int:
    return (seq - START) % 2**32


def _after_outage(p: object) -> bool:
    """The first pose after the crash: stale before, and silent longer than any CPU hiccup."""
    return bool(p.stale_before and p.silent_ns_before > 400e6)  # type: ignore[attr-defined]


def test_loss_crash_restart_and_garbage_are_counted_and_recorded(tmp_path: Path) -> None:
    cell = Cell(tmp_path, robot_sim={"start_seqno": START,
                                     "faults": {"drop_fraction": 0.05, "seed": SEED}},
                rws_supervisor={"backoff_max_s": 0.4, "timeout_s": 0.5})
    out = tmp_path / "faults.mcap"
    pose_key, stream_key = cell.key("robot", "pose"), cell.key("stream", "egm")
    try:
        w = cell.watch("robot/pose", "stream/egm", "diag/*", "test/state")
        for name in ("recorder", "egm_ingest", "rws_supervisor"):
            cell.start(name, *(["--output", str(out)] if name == "recorder" else []), wait=False)
        for name in ("recorder", "egm_ingest", "rws_supervisor"):
            cell.wait_alive(name)
        epoch = str(time.time_ns())
        cell.start("robot_sim", "--epoch-ns", epoch)
        w.wait_for(pose_key, lambda p: 100 < p.seq < 2**31, timeout=15)  # crossed the wrap
        w.wait_for(cell.key("test", "state"), lambda s: s.reachable, timeout=10)

        cell.kill("robot_sim")
        stale = w.wait_for(stream_key, lambda e: e.stale, timeout=2)
        assert 50e6 <= stale.silent_ns < 1e9
        w.wait_for(cell.key("diag", "egm_ingest"), lambda d: d.state == "stale", timeout=2)
        w.wait_for(cell.key("test", "state"), lambda s: not s.reachable, timeout=5)
        time.sleep(0.5)

        cell.start("robot_sim", "--epoch-ns", epoch)
        t_ready = time.monotonic_ns()
        back = w.wait_for(pose_key, _after_outage, timeout=5)
        t_back = next(s.t_ns for s in w.items(pose_key) if _after_outage(s.msg))
        assert (t_back - t_ready) / 1e9 < 1.0, "ingest did not resume within 1 s"
        assert back.silent_ns_before > 500e6 and back.gap_before > 100 and not back.restart_before

        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for i in range(5):
                s.sendto(b"\x0a\x02\x08" + bytes([i]), ("127.0.0.1", cell.cfg.egm_ingest.port))
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.2", 0))  # a second sender on the cell network: not the robot
            s.sendto(b"\x00" * 20, ("127.0.0.1", cell.cfg.egm_ingest.port))
        sup = w.wait_for(cell.key("diag", "rws_supervisor"),
                         lambda d: d.state == "ok" and d.extra["rws_logins"] == 2, timeout=10)
        assert sup.extra["rws_logins"] == 2  # re-authenticated once after the restart
        time.sleep(1.0)

        assert cell.stop("robot_sim") == 0
        time.sleep(0.3)
        sim = w.last(cell.key("diag", "robot_sim"))  # the final one, published at shutdown
        assert cell.stop("egm_ingest") == 0
        time.sleep(0.3)
        ingest = w.last(cell.key("diag", "egm_ingest"))
        assert cell.stop("recorder") == 0
    finally:
        cell.close()

    poses = w.msgs(pose_key)
    ks = [_k(p.seq) for p in poses]
    assert ks == sorted(set(ks)), "poses out of order or duplicated"
    i_back = next(i for i, p in enumerate(poses) if _after_outage(p))
    outage = set(range(ks[i_back - 1] + 1, ks[i_back]))
    missing = set(range(ks[0], ks[-1] + 1)) - set(ks)
    dropped = {k for k in range(ks[0], ks[-1] + 1) if drop_decision(SEED, (START + k) % 2**32,
                                                                       0.05)}
    assert missing - outage == dropped - outage  # exactly the datagrams the simulator dropped
    assert dropped - outage, "the seeded loss dropped nothing"
    assert ingest.gaps == len(missing) == sum(p.gap_before for p in poses)
    assert poses[i_back].gap_before == len(outage)
    # the restarted simulator's own count: every drop between its first and last datagram sent
    run2 = ks[i_back:]
    assert len(missing & set(range(run2[0], run2[-1]))) == (
        sim.dropped - sim.extra["dropped_head"] - sim.extra["dropped_tail"])
    assert ingest.received == ingest.published == len(poses)  # nothing received was lost
    # header tm is the controller's cycle clock (its real EGM period, floored to whole ms),
    # across drops and the restart
    period_ns = round(cell_params(cell.cfg).egm_period_s * 1e9)
    assert [p.robot_tm_ms for p in poses] == [cycle_tm_ms(_k(p.seq), period_ns, TM_AT_CYCLE_0_MS)
                                              for p in poses]
    assert ingest.extra["implausible"] == 0
    assert (ingest.malformed, ingest.rejected, ingest.duplicates) == (5, 1, 0)
    assert ingest.stale_periods >= 2  # the crash, the final stop (and any CPU hiccup > 50 ms)

    rec = decode_with_embedded_schemas(out)
    assert [m.seq for _, _, m in rec[pose_key]] == [p.seq for p in poses]
    events = [(m.stale, m.next_seq) for _, _, m in rec[stream_key]]
    assert (True, 0) in events and (False, poses[i_back].seq) in events
    recorded = [m for _, _, m in rec[cell.key("diag", "egm_ingest")]]
    assert recorded[-1].gaps == ingest.gaps and recorded[-1].stale_periods >= 1
    states = [m for _, _, m in rec[cell.key("test", "state")]]
    assert [s.reachable for s in states].count(False) >= 1 and states[-1].reachable is False
