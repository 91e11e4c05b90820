"""`loadcomp run` as a subprocess on loopback: the recording it writes is complete and decodable."""

from __future__ import annotations

import socket
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from loadcomp.runtime.config import load_config
from loadcomp.sim import CellModel, CellParams, cell_params
from tests.helpers import killed_logs, start_run, wait_up, write_pipeline
from tests.live_runs import SHORT_SIM, LiveRun
from tests.mcap_check import decode_with_embedded_schemas


def _assert_contiguous(seqs: list[int], what: str) -> None:
    gaps = [(a, b) for a, b in zip(seqs, seqs[1:], strict=False) if b != a + 1]
    assert not gaps, f"{what}: sequence gaps {gaps[:5]}"


def _assert_wrenches_contiguous(rec: dict[str, list]) -> None:
    """The RDT sequence restarts at 1 only where the box was restarted: netft_ingest saw the
    stream silent (a stale event) and re-sent start (a loaded machine can stall the simulated box
    that long now and then: at most once per run here); within each streaming session, no gap."""
    wrenches = rec["cell1/ft/wrench"]
    seqs = [m.seq for _, _, m in wrenches]
    cuts = [i for i in range(1, len(seqs)) if seqs[i] < seqs[i - 1]]
    stale = [lt for lt, _, m in rec.get("cell1/stream/rdt", []) if m.stale]
    assert len(cuts) <= 1 and len(stale) >= len(cuts), (cuts, stale)
    for i in cuts:
        assert seqs[i] == 1 and any(lt <= wrenches[i][0] for lt in stale), (i, seqs[i], stale)
    for a, b in zip([0, *cuts], [*cuts, len(seqs)], strict=True):
        _assert_contiguous(seqs[a:b], "wrench")


def _rate(samples: list[tuple[int, int, object]]) -> float:
    t = [s[0] for s in samples]
    return (len(t) - 1) / ((t[-1] - t[0]) / 1e9)


@pytest.fixture(scope="module")
def run(default_run: LiveRun) -> tuple[Path, dict[str, list]]:
    """The pipeline file and what `loadcomp run` recorded with it (the suite's default run)."""
    assert default_run.returncode == 0, default_run.err + killed_logs(
        default_run.out.with_suffix(".logs"), default_run.err)
    assert default_run.out.exists()
    return default_run.cfg, default_run.decoded()


@pytest.fixture(scope="module")
def recording(run: tuple[Path, dict[str, list]]) -> dict[str, list]:
    return run[1]


def test_rates_and_no_gaps(recording: dict[str, list]) -> None:
    poses, wrenches = recording["cell1/robot/pose"], recording["cell1/ft/wrench"]
    assert 225 <= _rate(poses) <= 275, _rate(poses)
    assert 900 <= _rate(wrenches) <= 1100, _rate(wrenches)
    _assert_contiguous([m.seq for _, _, m in poses], "pose")
    _assert_wrenches_contiguous(recording)
    # log_time is the receive time carried in the message
    assert all(lt == m.recv_time_ns for lt, _, m in poses[:100])


def test_the_interferometer_is_recorded_sample_by_sample_as_the_instrument_took_it(
        run: tuple[Path, dict[str, list]]) -> None:
    cfg, recording = run
    assert "cell1/ref/depths" not in recording  # the bus-only batches are split by the recorder
    got = [m for _, _, m in recording["cell1/ref/depth"]]
    _assert_contiguous([m.seq for m in got], "ref/depth")
    assert len(got) > 5000  # 1 kHz over the run
    seq = np.array([m.seq for m in got])
    params = cell_params(load_config(cfg))
    arr = CellModel(params).ref_depth_arrays((seq[-1] + 1) / params.itf_rate_hz + 1.0)
    np.testing.assert_array_equal([m.displacement_mm for m in got], arr.displacement_mm[seq])
    np.testing.assert_array_equal([m.head_a_mm for m in got], arr.head_a_mm[seq])


def test_test_state_and_compensated_force(recording: dict[str, list]) -> None:
    states = [m for _, _, m in recording["cell1/test/state"]]
    assert any(s.running for s in states) and states[0].running is False
    forces = [m for _, _, m in recording["cell1/force/diff"]]
    tared = [f for f in forces if f.tared]
    assert len(tared) > 1000
    m = CellParams().tool_mass_kg  # the simulated tool, tared at the start
    assert m - 0.3 < tared[0].m_tool_kg < m + 0.3
    assert not any(f.late for f in forces)
    assert len(recording["cell1/estimate/diff"]) > 0.9 * len(recording["cell1/robot/pose"])
    assert max(f.fz_comp_n for f in tared) > 500  # 50 mm into TA22 (14.6 N/mm)


def test_every_service_reported_diag(recording: dict[str, list]) -> None:
    for svc in (
        "egm_ingest",
        "netft_ingest",
        "rws_supervisor",
        "estimator",
        "compensator",
        "robot_sim",
        "netft_sim",
        "router",
    ):
        assert recording[f"cell1/diag/{svc}"], svc


def test_garbage_datagrams_are_counted_and_nothing_is_lost(tmp_path: Path) -> None:
    cfg_path = write_pipeline(tmp_path, sim=SHORT_SIM)
    cfg = yaml.safe_load(cfg_path.read_text())
    out = tmp_path / "garbage.mcap"
    proc = start_run(cfg_path, out, 5)
    try:
        wait_up(proc)
        time.sleep(1.0)
        n = 40
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for i in range(n):
                junk = bytes([0xFF, i]) * (3 + i % 7)  # never a valid EgmRobot nor a 36-byte record
                s.sendto(junk, ("127.0.0.1", cfg["egm_ingest"]["port"]))
                s.sendto(junk, ("127.0.0.1", cfg["netft_ingest"]["local_port"]))
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 0, err + killed_logs(out.with_suffix(".logs"), err)
    rec = decode_with_embedded_schemas(out)
    egm_diag = rec["cell1/diag/egm_ingest"][-1][2]
    assert egm_diag.malformed == n
    netft_diag = rec["cell1/diag/netft_ingest"][-1][2]  # its socket is connected to the box's port:
    assert (netft_diag.malformed, netft_diag.rejected) == (0, 0)  # the kernel drops the rest
    _assert_contiguous([m.seq for _, _, m in rec["cell1/robot/pose"]], "pose")
    _assert_wrenches_contiguous(rec)
