"""loadcomp diagnose: a case's peak deviations split into acceleration, force front and peak
shape against the simulated cell's truth."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

from loadcomp.analysis.diagnose import diagnose_case
from loadcomp.commands.diagnose import campaign_seed
from loadcomp.runtime.config import load_config
from loadcomp.sim import generalisation_cases, validation_cases
from tests.helpers import ROOT, loadcomp
from tests.recording.conftest import write_synthetic

CASE = "TA22-50mm-100cpm-12x"


def test_the_parts_go_where_the_error_was_made() -> None:
    """Calibrated, the load cell's front is right to a few hundredths of a kgf and the truth sits
    within a few ms of the force timeline; the fusion's acceleration error is a fraction of the
    second difference's. With the load cell's gain 3 % off, the front's part moves by ≈ 3 % of
    the peak while each estimator's acceleration part stays where it was."""
    cfg = load_config(ROOT / "pipeline.yaml")
    d = diagnose_case(cfg, CASE, 3, ("diff", "accel_kfl"))
    assert abs(d.truth_offset_ms) < 10.0 and d.front_rms_n < 3.0
    by = {r.estimator: r for r in d.rows}
    assert set(by) == {"diff", "accel_kfl"} and all(r.n >= 5 for r in d.rows)
    for r in d.rows:
        assert abs(r.force_front_kgf) < 0.1, r
        assert r.acceleration_kgf + r.force_front_kgf + r.peak_shape_kgf == pytest.approx(
            r.deviation_kgf)
    assert by["accel_kfl"].accel_rms_mm_s2 < 0.3 * by["diff"].accel_rms_mm_s2
    off = diagnose_case(cfg, CASE, 3, ("diff", "accel_kfl"), adjust=lambda s: replace(
        s, calibration=replace(s.calibration, gain=s.calibration.gain * 1.03)))
    for r in off.rows:  # 3 % of a peak of ≈ 70 kgf (the TA22 spring at 50 mm): 1–3 kgf
        moved = r.force_front_kgf - by[r.estimator].force_front_kgf
        assert 1.0 < abs(moved) < 3.0, r
        assert r.acceleration_kgf == pytest.approx(by[r.estimator].acceleration_kgf, abs=0.02)


def test_the_command_diagnoses_a_case_with_the_campaigns_seed() -> None:
    assert [campaign_seed(c) for c in validation_cases()] == list(range(1, 16))
    assert campaign_seed(generalisation_cases()[0]) == 101 and campaign_seed(CASE) == 1
    out = loadcomp("diagnose", CASE, "-e", "arm", "--json", "--config",
                   str(ROOT / "pipeline.yaml"))
    d = json.loads(out.stdout)
    assert d["case"] == CASE and d["seed"] == 1 and [r["estimator"] for r in d["rows"]] == ["arm"]
    bad = loadcomp("diagnose", "TA99-1mm-1cpm", "--config", str(ROOT / "pipeline.yaml"),
                   check=False)
    assert bad.returncode == 2 and "TA99" in bad.stderr


def test_a_recording_of_the_simulated_cell_is_diagnosed_against_the_truth_it_recorded(
        tmp_path: Path) -> None:
    """The same session as a case and as a recording of it: the same parts; a recording without
    the simulator's truth (a real cell's) is refused, saying why."""
    cfg = ROOT / "pipeline.yaml"
    rec = tmp_path / "sim.mcap"
    loadcomp("simulate", "--case", CASE, "--seed", "3", "--out", str(rec), "-e", "arm")
    got = json.loads(loadcomp("diagnose", str(rec), "--json").stdout)
    want = diagnose_case(load_config(cfg), CASE, 3, ("arm",))
    assert got["seed"] is None and got["case"] == str(rec)
    (row,) = got["rows"]
    assert row["estimator"] == "arm" and row["n"] == want.rows[0].n
    for part in ("deviation_kgf", "acceleration_kgf", "force_front_kgf", "peak_shape_kgf"):
        assert row[part] == pytest.approx(getattr(want.rows[0], part), abs=1e-9), part
    bare = tmp_path / "real.mcap"
    write_synthetic(bare, 2.0)
    out = loadcomp("diagnose", str(bare), check=False)
    assert out.returncode == 2 and "sim/truth" in out.stderr
