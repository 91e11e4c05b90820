"""netft_ingest against netft_sim, as real processes: loss, bias, crash, restart, stop.

One run covers: real-time streaming started by the ingest; 5 % of the records dropped on purpose
(seeded) — the ingest's gaps are exactly the dropped records and equal the simulator's count;
software bias on ``<cell>/cmd/netft/bias``; netft_sim killed (SIGKILL) mid-run — the stream goes
stale, the ingest keeps re-sending start; netft_sim restarted — streaming resumes within 1 s in a
new session; stop sent on shutdown; the recording holds the events and the counters.
"""

from __future__ import annotations

import socket
import time
from itertools import pairwise
from pathlib import Path

import numpy as np
import pytest

from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.protocols.udp import drop_decision
from loadcomp.sim import cell_params
from tests.mcap_check import decode_with_embedded_schemas
from tests.services.cellproc import Cell

pytestmark = pytest.mark.slow
SEED = 3
STEP = 7  # ft_sequence per record at 1 kHz (the box's 7 kHz clock)


def test_loss_bias_crash_restart_and_stop(tmp_path: Path) -> None:
    # a long free-air idle: the box is killed and restarted while the tool hangs at rest, however
    # slowly this machine starts processes
    cell = Cell(tmp_path, netft_sim={"faults": {"drop_fraction": 0.05, "seed": SEED}},
                sim={"idle_before_s": 60.0},
                netft_ingest={"restart_after_ms": 100.0})  # the box's own restart rule
    out = tmp_path / "netft.mcap"
    wkey, skey = cell.key("ft", "wrench"), cell.key("stream", "rdt")
    dkey, simkey = cell.key("diag", "netft_ingest"), cell.key("diag", "netft_sim")
    try:
        w = cell.watch("ft/wrench", "stream/rdt", "diag/*")
        cell.start("recorder", "--output", str(out), wait=False)
        cell.start("netft_ingest")
        cell.wait_alive("recorder")
        epoch = str(time.time_ns())
        cell.start("netft_sim", "--epoch-ns", epoch)
        w.wait_for(wkey, lambda m: m.seq > 600, timeout=10)
        before = np.mean([m.force_n for m in w.msgs(wkey)[-50:]])
        hang = -cell_params(cell.cfg).tool_mass_kg * 9.80665  # the tool hanging from the sensor
        assert hang - 3 < before < hang + 3  # (compression negative)

        cell.put("cmd/netft/bias", pb.Command(seq=1, origin="test").SerializeToString())
        w.wait_for(simkey, lambda d: d.extra.get("bias_commands") == 1, timeout=3)
        n = len(w.msgs(wkey))
        w.wait_for(wkey, lambda m: len(w.msgs(wkey)) > n + 100, timeout=3)
        assert abs(np.mean([m.force_n for m in w.msgs(wkey)[-50:]])) < 1.0

        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as junk:
            junk.bind(("127.0.0.2", 0))  # not the box: its connected socket never sees it
            junk.sendto(bytes(36), ("127.0.0.1", cell.cfg.netft_ingest.local_port))
            for i in range(3):  # garbage requests: counted by the box, which keeps streaming
                junk.sendto(b"\x12\x34\x00" + bytes([0x50 + i]),
                            ("127.0.0.1", cell.cfg.netft.rdt_port))
        box = w.wait_for(simkey, lambda d: d.malformed == 3, timeout=3, new=True)
        assert box.extra["streaming"] == 1
        cell.kill("netft_sim")
        stale = w.wait_for(skey, lambda e: e.stale, timeout=2)
        assert 100e6 <= stale.silent_ns < 1e9
        starts = w.wait_for(dkey, lambda d: d.state == "stale", timeout=2).extra["start_commands"]
        time.sleep(0.6)
        session = w.msgs(wkey)[-1].session  # the old box's session, before the new box can answer
        cell.start("netft_sim", "--epoch-ns", epoch)
        t_ready = time.monotonic_ns()
        back = w.wait_for(wkey, lambda m: m.session > session, timeout=5)
        t_back = next(s.t_ns for s in w.items(wkey) if s.msg.session > session)
        assert (t_back - t_ready) / 1e9 < 1.0, "ingest did not resume within 1 s"
        assert back.stale_before and abs(back.force_n - before) < 5  # new box process: no bias
        time.sleep(1.0)

        assert cell.stop("netft_ingest") == 0  # sends stop
        w.wait_for(simkey, lambda d: d.extra.get("stop_commands") == 1
                   and d.extra.get("streaming") == 0, timeout=3)
        ingest = w.last(dkey)
        assert cell.stop("netft_sim") == 0
        time.sleep(0.3)
        sim = w.last(simkey)
        assert cell.stop("recorder") == 0
    finally:
        cell.close()

    assert ingest.extra["start_commands"] > starts  # re-sent while the box was gone
    ws = w.msgs(wkey)
    assert ingest.received == ingest.published == len(ws) and ingest.duplicates == 0
    assert (ingest.rejected, ingest.malformed, ingest.extra["implausible"]) == (0, 0, 0)
    assert ingest.gaps == sum(m.gap_before for m in ws)
    for a, b in pairwise(ws):
        if b.session != a.session:
            continue
        assert b.seq - a.seq - 1 == b.gap_before
        assert b.ft_sequence - a.ft_sequence == STEP * (b.gap_before + 1)
        lost = range(a.ft_sequence + STEP, b.ft_sequence, STEP)
        assert all(drop_decision(SEED, ft, 0.05) for ft in lost)
    assert not any(drop_decision(SEED, m.ft_sequence, 0.05) for m in ws)
    last = [m for m in ws if m.session == ws[-1].session]
    assert sim.extra["start_commands"] >= 1
    # the restarted box's own count: every record it dropped but the ones after the last sent
    assert sum(m.gap_before for m in last) == sim.dropped - sim.extra["dropped_tail"] > 0

    rec = decode_with_embedded_schemas(out)
    assert len(rec[wkey]) == len(ws)
    outage = [m.stale for _, _, m in rec[skey] if m.silent_ns > 400e6]
    assert outage[:1] == [False] and [m.stale for _, _, m in rec[skey]].count(True) >= 1
    assert [m.text for _, _, m in rec[cell.key("cmd", "netft", "bias")]] == [""]
    final = [m for _, _, m in rec[dkey]][-1]
    assert final.gaps == ingest.gaps and final.stale_periods >= 1
