"""`loadcomp run --free-air`: the pipeline of a free-air reference run."""

from __future__ import annotations

from pathlib import Path

import yaml

from loadcomp.commands.calibrate import free_air_pipeline
from loadcomp.runtime.config import load_config
from tests.helpers import write_pipeline


def test_a_free_air_run_takes_the_object_away_and_no_reference(tmp_path: Path) -> None:
    (tmp_path / "ref.yaml").write_text("source: x\nmotions: []\n")
    cfg = write_pipeline(tmp_path, sim={"test_object": "TA22"},
                         peaks={"free_air_reference": "ref.yaml", "tolerance_kgf": 0.3})
    (tmp_path / "derived").mkdir()
    out = free_air_pipeline(cfg, tmp_path / "derived")
    free = load_config(out)
    assert free.peaks.free_air_run and free.peaks.free_air_reference is None
    assert free.peaks.tolerance_kgf == 0.3  # the rest as it was
    assert free.sim["test_object"] == "free"
    assert load_config(cfg).peaks.free_air_reference == tmp_path / "ref.yaml"  # untouched
    assert yaml.safe_load(out.read_text())["peaks"]["free_air_run"] is True
