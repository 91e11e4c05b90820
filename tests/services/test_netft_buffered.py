"""netft_ingest against netft_sim at the box's top rate: 7 kHz, buffered streaming (0x0003).

With ``rdt_mode: auto`` the ingest asks for buffered streaming above 1 kHz; the box packs
``comrdtbsiz`` (here 7) records per datagram. Every record arrives, in order, one ft_sequence
step apart, and the datagrams are 1/7 of the records. ``ft/config`` says so: the box's rate,
buffer, filter and rating, the mode, and the stream's measured rate (7 kHz), once a second.
"""

from __future__ import annotations

import time
from itertools import pairwise
from pathlib import Path

import pytest

from loadcomp.protocols.ingest import rdt_start_command
from loadcomp.protocols.rdt import CMD_START_BUFFERED, CMD_START_REALTIME
from loadcomp.sim import CellParams
from tests.services.cellproc import Cell

pytestmark = pytest.mark.slow


def test_start_command_by_mode_and_rate() -> None:
    assert rdt_start_command("auto", 1000) == CMD_START_REALTIME
    assert rdt_start_command("auto", 7000) == CMD_START_BUFFERED
    assert rdt_start_command("realtime", 7000) == CMD_START_REALTIME
    assert rdt_start_command("buffered", 100) == CMD_START_BUFFERED
    with pytest.raises(ValueError, match="expected auto, realtime or buffered"):
        rdt_start_command("fast", 7000)


def test_7_khz_buffered_stream_arrives_whole(tmp_path: Path) -> None:
    cell = Cell(tmp_path, sim={"rdt_rate_hz": 7000, "rdt_buffer_size": 7, "idle_before_s": 30.0})
    wkey, dkey, simkey = (cell.key("ft", "wrench"), cell.key("diag", "netft_ingest"),
                          cell.key("diag", "netft_sim"))
    ckey = cell.key("ft", "config")
    try:
        w = cell.watch("ft/wrench", "diag/*", "ft/config")
        cell.start("netft_ingest")
        cell.start("netft_sim", "--epoch-ns", str(time.time_ns()))
        w.wait_for(wkey, lambda m: m.seq > 14_000, timeout=20)  # 2 s of records
        assert cell.stop("netft_ingest") == 0
        w.wait_for(simkey, lambda d: d.extra.get("streaming") == 0, timeout=3, new=True)
        time.sleep(0.3)
        sim, ingest = w.last(simkey), w.last(dkey)
        assert cell.stop("netft_sim") == 0
    finally:
        cell.close()
    ws = w.msgs(wkey)
    assert ingest.received == ingest.published == len(ws) == sim.published
    assert ingest.gaps == 0 and ingest.malformed == 0
    assert all(b.seq == a.seq + 1 and b.ft_sequence == a.ft_sequence + 1 for a, b in pairwise(ws))
    assert sim.extra["datagrams"] * 7 == sim.published  # 7 records per datagram
    configs = w.items(ckey)
    assert len(configs) >= 2 and all(c.msg.source == "netftapi2.xml" for c in configs)
    gaps_s = [(b.t_ns - a.t_ns) / 1e9 for a, b in pairwise(configs)]
    assert max(gaps_s) < 1.6  # once a second (and at start)
    c = configs[-1].msg
    assert (c.rdt_rate_hz, c.buffer_size, c.mode, c.records_per_datagram) == (
        7000, 7, "buffered", 7)
    assert (c.filter_index, c.filter_cutoff_hz) == (7, 8.0)  # the simulated box's filter
    full = CellParams()  # the simulated box's rating (cfgmr): its calibration's full scale
    assert list(c.rating) == [full.ft_full_scale_n] * 3 + [full.ft_full_scale_torque_nm] * 3
    assert c.force_scale_n == 1e-5
    assert abs(c.measured_rate_hz - 7000) < 1 and not c.rate_mismatch
