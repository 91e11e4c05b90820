"""The calibration file: the simulated cell's default is the calibration procedure run on it
(regenerated here, not pasted); settings take what it measured; preflight counts it."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from loadcomp.processing.estimators import estimator_names
from loadcomp.processing.settings import NodeSettings
from loadcomp.runtime.calibration_file import load_calibration
from loadcomp.runtime.config import load_config, parse_config
from loadcomp.runtime.preflight import calibration_gap
from tests.helpers import loadcomp

ROOT = Path(__file__).resolve().parents[2]
DEFAULT = ROOT / "cell1.calibration.yaml"


def _close(a: Any, b: Any, path: str = "") -> None:
    if isinstance(a, dict):
        assert set(a) == set(b), path
        for k in a:
            _close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _close(x, y, f"{path}[{i}]")
    elif isinstance(a, float) and isinstance(b, (int, float)):
        assert math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-9), f"{path}: {a} != {b}"
    else:
        assert a == b, path


def test_the_default_calibration_file_is_the_procedure_run_on_the_simulated_cell() -> None:
    from loadcomp.analysis.campaign import DEFAULT_ESTIMATORS, simulated_calibration

    shipped = load_calibration(DEFAULT)
    again, ident = simulated_calibration(load_config(ROOT / "pipeline.yaml"),
                                         DEFAULT_ESTIMATORS)
    _close(again.model_dump(mode="json"), shipped.model_dump(mode="json"))
    # what it found on the simulated cell, told nothing but what the box reports
    assert shipped.egm_period_s == pytest.approx(4.032e-3, rel=1e-3)
    assert shipped.loadcell.filter_stages == 2
    assert ident.arm.rms_n < 0.3 * ident.arm.rms_rigid_n
    se = shipped.loadcell.settling  # from the spring step, with its fit beside it
    assert se is not None and ident.settings.calibration.settle_fraction == se.fraction
    fit = shipped.provenance["identification"]["settling"]
    assert fit["fraction"] == pytest.approx(se.fraction, abs=1e-7)
    assert fit["hold"]["rms_n"] < 0.3 * fit["hold"]["rms_none_n"]
    assert "calibration-step" in shipped.provenance["step"]
    cr = shipped.loadcell.creep  # the 5 min hold resolves the creep: inverted after it
    assert cr is not None and ident.settings.calibration.creep_fraction == cr.fraction
    assert fit["creep_fraction"] == pytest.approx(cr.fraction, abs=1e-7)
    assert cr.time_s > 10 * se.time_s
    # the accelerometer's axis from the calibration run's stationary stretch: the mounting tilt
    from loadcomp.sim import cell_params

    acc = shipped.accelerometer
    assert acc is not None
    tilt = math.degrees(math.acos(acc.axis[2]))
    assert tilt == pytest.approx(cell_params(load_config(ROOT / "pipeline.yaml")).acc_tilt_deg,
                                 abs=0.05)
    # the free-air run ranks the estimators: the rigid ones miss the arm's lag at the bottom
    rank = shipped.provenance["estimators"]
    assert rank["deploy"] == {"egm+ft": "arm", "egm+ft+accel": "accel_kfl"}
    worst = rank["worst_step_kgf"]
    assert worst["arm"] < 0.5 * min(worst[n] for n in ("diff", "ldd", "fcfe", "kf"))


def test_settings_take_the_calibration_file(tmp_path: Path) -> None:
    data = yaml.safe_load((ROOT / "pipeline.yaml").read_text())
    data["compensator"]["calibration"] = str(DEFAULT)
    data["estimator"]["estimators"] = [{"name": "diff"}, {"name": "arm"},
                                       {"name": "arm", "params": {"zeta": 0.5}}]
    cfg = parse_config(data)
    assert calibration_gap(cfg.compensator) is None
    st = NodeSettings.from_config(cfg)
    f = load_calibration(DEFAULT)
    assert st.ts_s == f.egm_period_s
    assert st.calibration.filter_stages == f.loadcell.filter_stages
    assert st.calibration.regularise_hz == f.loadcell.regularise_hz
    assert st.calibration.gain == f.loadcell.gain
    assert f.loadcell.settling is not None
    assert st.calibration.settle_fraction == f.loadcell.settling.fraction
    assert st.calibration.settle_time_s == f.loadcell.settling.time_s
    arm = dict(st.estimators[1].params)
    assert arm == {"f_hz": f.arm.f_hz, "zeta": f.arm.zeta}
    assert dict(st.estimators[2].params)["zeta"] == 0.5  # a configured parameter wins
    assert st.estimators[0].delay_samples == f.delays_samples["diff"]
    assert st.tare.expected_mass_kg == f.tool_mass_kg
    assert st.calibration_source is not None and "sha256:" in st.calibration_source
    assert f.accelerometer is not None and st.accel_axis == f.accelerometer.axis
    from loadcomp.processing.node import EstimationNode

    node = EstimationNode(st.with_estimators(st.estimators[:1]))
    np.testing.assert_allclose(node.accel.axis, f.accelerometer.axis, atol=1e-7)
    back = NodeSettings.from_description(json.loads(json.dumps(st.describe())))
    assert back == st
    # a recording made before calibration files replays with its own settings
    old = st.describe()
    for k in ("filter_stages", "regularise_hz", "settle_fraction", "settle_time_s"):
        del old["calibration"][k]
    del old["calibration_source"]
    del old["accel_axis"]
    assert NodeSettings.from_description(old).calibration.filter_stages == 1
    assert NodeSettings.from_description(old).calibration.settle_fraction == 0.0
    assert NodeSettings.from_description(old).accel_axis == (0.0, 0.0, 1.0)


def test_a_bad_calibration_file_names_itself(tmp_path: Path) -> None:
    bad = tmp_path / "bad.calibration.yaml"
    bad.write_text("egm_period_s: -1\n")
    with pytest.raises(ValueError, match="bad.calibration.yaml"):
        NodeSettings().with_calibration_file(bad)


def test_calibrate_takes_every_estimator_the_recording_can_feed() -> None:
    from loadcomp.commands.calibrate import every_estimator

    st = NodeSettings.from_config(load_config(ROOT / "pipeline.yaml"))
    assert {e.label for e in every_estimator(st, accel=True)} == set(estimator_names())
    # no accelerometer recorded: nothing to fit the fusion's delays to, nor to rank it on
    assert {e.label for e in every_estimator(st, accel=False)} == set(estimator_names()) - {
        "accel_kf", "accel_kfl"}
    assert every_estimator(st, accel=False)[:len(st.estimators)] == list(st.estimators)


@pytest.mark.slow
def test_calibrate_command_on_recordings_of_the_procedure(tmp_path: Path) -> None:
    from concurrent.futures import ThreadPoolExecutor

    cal_run, step = tmp_path / "calibration.mcap", tmp_path / "step.mcap"
    out = tmp_path / "cell.calibration.yaml"
    with ThreadPoolExecutor(2) as pool:  # the two recordings side by side (two processes)
        runs = [pool.submit(loadcomp, "simulate", "--case", case, "--seed", seed, "--out", str(p),
                            timeout=600)
                for case, seed, p in (("calibration", "2001", cal_run),
                                      ("calibration-step", "2002", step))]
        for r in runs:
            r.result()
    loadcomp("calibrate", "--static", str(ROOT / "tests/data/spring_rate_ta22.csv"),
             "--free-air", str(cal_run), "--step", str(step), "--out", str(out), timeout=600)
    f = load_calibration(out)
    assert f.loadcell.settling is not None and str(step) in f.provenance["step"]
    assert 0 < f.loadcell.settling.fraction < 0.02 and f.loadcell.settling.time_s > 0
    assert f.loadcell.creep is not None and f.loadcell.creep.time_s > f.loadcell.settling.time_s
    assert f.egm_period_s == pytest.approx(4.032e-3, rel=1e-3)
    assert f.loadcell.filter_stages == 2 and f.loadcell.filter_hz == 8.0
    assert 4.0 < f.arm.f_hz < 16.0
    assert str(cal_run) in f.provenance["free_air"]
    assert set(f.delays_samples) == set(estimator_names())  # configured or not: ready to deploy
    rank = f.provenance["estimators"]
    assert rank["deploy"]["egm+ft"] == "arm"  # another seed, the same choice
    assert set(rank["worst_step_kgf"]) == set(estimator_names())
    assert all(len(v) == 6 for v in rank["steps_kgf"].values())  # the procedure's six rows
    missing = loadcomp("calibrate", "--static", str(tmp_path / "none.csv"), "--free-air",
                       str(cal_run), "--out", str(out), check=False)
    assert missing.returncode == 1 and "no such file" in " ".join(missing.stderr.split())




def test_a_recording_keeps_the_calibration_it_was_made_with(tmp_path: Path) -> None:
    from loadcomp.recording.reading import settings_from_metadata
    from loadcomp.recording.recorder import calibration_metadata
    from loadcomp.runtime.redaction import recorded_config_json

    f = tmp_path / "cell.calibration.yaml"
    f.write_text(DEFAULT.read_text())
    data = yaml.safe_load((ROOT / "pipeline.yaml").read_text())
    data["compensator"]["calibration"] = str(f)
    cfg = parse_config(data)
    meta = {"pipeline": {"config_json": recorded_config_json(cfg)},
            "calibration": calibration_metadata(cfg)}
    assert meta["calibration"]["status"] == "calibrated"
    assert meta["calibration"]["file_sha256"] in NodeSettings.from_config(cfg).calibration_source
    f.write_text("egm_period_s: 0.004\n")  # the file changes (or goes) after the run
    st = settings_from_metadata(meta)
    assert st.ts_s == load_calibration(DEFAULT).egm_period_s
    assert st.calibration.filter_stages == load_calibration(DEFAULT).loadcell.filter_stages
