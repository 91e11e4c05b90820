"""``loadcomp run --procedure calibration``: the simulated controller runs the calibration
procedure's table; a real robot is told to load it into RAPID itself."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from loadcomp.commands.calibrate import procedure_pipeline
from loadcomp.runtime.config import load_config
from loadcomp.sim import cell_params
from loadcomp.sim.cases import CALIBRATION_STEPS
from tests.helpers import loadcomp, write_pipeline


def test_the_procedure_pipeline_runs_the_calibration_table(tmp_path: Path) -> None:
    cfg_path = write_pipeline(tmp_path)
    (tmp_path / "p").mkdir()
    out = procedure_pipeline(cfg_path, "calibration", tmp_path / "p")
    p = cell_params(load_config(out))
    assert p.test_object == "free" and p.procedure == CALIBRATION_STEPS
    before = yaml.safe_load(cfg_path.read_text())
    after = yaml.safe_load(out.read_text())
    assert {k: v for k, v in after.items() if k != "sim"} == \
        {k: v for k, v in before.items() if k != "sim"}  # nothing else changes
    case = cell_params(load_config(procedure_pipeline(cfg_path, "TA22-30mm-60cpm-5x",
                                                      tmp_path / "p")))
    assert case.test_object == "TA22" and case.procedure[0].depth_mm == 30.0


def test_a_real_robot_or_an_unknown_procedure_is_refused(tmp_path: Path) -> None:
    real = write_pipeline(tmp_path, services={"robot_sim": {"enabled": False}})
    with pytest.raises(ValueError, match="RAPID"):
        procedure_pipeline(real, "calibration", tmp_path)
    with pytest.raises(ValueError, match="bad case name"):
        procedure_pipeline(write_pipeline(tmp_path), "warmup", tmp_path)
    r = loadcomp("run", "--config", str(write_pipeline(tmp_path)), "--procedure", "warmup",
                 "--quiet", check=False)
    assert r.returncode == 2 and "bad case name" in " ".join(r.stderr.split())


def test_the_procedure_pipeline_runs_the_spring_step(tmp_path: Path) -> None:
    from loadcomp.sim.cases import CALIBRATION_STEP

    out = procedure_pipeline(write_pipeline(tmp_path), "calibration-step", tmp_path)
    p = cell_params(load_config(out))
    assert p.test_object == "TA22" and p.procedure == CALIBRATION_STEP
    assert p.procedure[0].hold_s > 0
