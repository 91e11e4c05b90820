"""``loadcomp identify-delay``: each estimator's matching delay from a free-air recording."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from loadcomp.runtime.calibration_file import load_calibration
from tests.helpers import ROOT, loadcomp


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("delay")
    out = {"free": tmp / "free.mcap", "spring": tmp / "spring.mcap"}
    loadcomp("simulate", "--case", "free-50mm-80cpm-10x", "-e", "diff", "-e", "ldd",
             "--out", str(out["free"]), "--json")
    loadcomp("simulate", "--case", "TA22-50mm-80cpm-5x", "--out", str(out["spring"]), "--json")
    return out


def test_delays_of_the_recorded_estimators(recordings: dict[str, Path]) -> None:
    rows = json.loads(loadcomp("identify-delay", str(recordings["free"]), "--json").stdout)
    assert [r["estimator"] for r in rows] == ["diff", "ldd"]
    # the identified delay is the estimator's own lag plus the cell's (the tool's motion against
    # the robot's pose, the box's filter, the two clocks), the same for both: their difference is
    # the difference of their own lags, give or take a fraction of a sample
    diff, ldd = rows
    own = ldd["nominal_samples"] - diff["nominal_samples"]
    assert abs((ldd["delay_samples"] - diff["delay_samples"]) - own) < 0.3, rows
    ts = load_calibration(ROOT / "cell1.calibration.yaml").egm_period_s  # the pipeline's EGM period
    for r in rows:
        assert r["delay_s"] == pytest.approx(r["delay_samples"] * ts)
        assert r["samples"] > 5000 and 0 < r["rms_n"] < 3.0  # noise and the arm's ringing
    text = loadcomp("identify-delay", str(recordings["free"])).stdout
    snippet = yaml.safe_load(text[text.index("estimator:\n"):])  # ready for pipeline.yaml
    assert snippet["estimator"]["estimators"] == [
        {"name": r["estimator"], "delay_samples": round(r["delay_samples"], 2)} for r in rows]


def test_a_harmonic_estimator_takes_the_recorded_rate(recordings: dict[str, Path]) -> None:
    proc = loadcomp("identify-delay", str(recordings["free"]), "-e", "harmonic", "--json")
    assert "harmonic: rate_cpm 80 from the recording's test state" in proc.stderr
    (row,) = json.loads(proc.stdout)
    assert row["estimator"] == "harmonic" and row["rms_n"] < 3.0


def test_refuses_a_recording_with_contact(recordings: dict[str, Path]) -> None:
    proc = loadcomp("identify-delay", str(recordings["spring"]), check=False)
    assert proc.returncode == 1 and "identify-delay needs free air" in proc.stderr
