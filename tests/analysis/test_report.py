"""The report: its tolerance and the reference's uncertainty from the recording's pipeline, U95
with the reference's share, excluded compressions listed with the reason."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from loadcomp.analysis.report import build_report, report_file
from loadcomp.analysis.simulate import case_session, simulate
from loadcomp.processing.estimation import EstimatorConfig
from loadcomp.processing.settings import NodeSettings
from loadcomp.runtime.config import PipelineConfig
from tests.helpers import loadcomp


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    cfg = PipelineConfig.model_validate({"peaks": {"tolerance_kgf": 0.05,
                                                   "reference_u_rel": 0.002}})
    st = NodeSettings.from_config(cfg).with_estimators([EstimatorConfig("diff", "diff")])
    out = tmp_path_factory.mktemp("rep") / "sim.mcap"
    simulate(case_session("TA22-50mm-100cpm-35x", 4, cfg), cfg, st, output=out)
    return out


def test_the_recordings_tolerance_and_reference_uncertainty_are_used(recording: Path) -> None:
    rep = report_file(recording)
    assert rep.tolerance_kgf == 0.05 and rep.reference_u_rel == 0.002
    s = rep.estimators["diff"].summary
    assert s.n == 30 and s.mean_reference_n is not None and s.u95_n is not None
    # U95 = 2·√(s²/n + (u_rel·F̄_ref)²): the reference's share is there
    assert s.u95_n >= 2 * 0.002 * s.mean_reference_n
    assert s.passed == (abs(s.mean_dev_kgf or 0.0) <= 0.05)
    loose = report_file(recording, tolerance_kgf=10.0, reference_u_rel=0.0)
    assert loose.estimators["diff"].summary.passed is True
    assert (loose.estimators["diff"].summary.u95_n or 0.0) < s.u95_n
    doc = json.loads(loadcomp("report", str(recording), "--json").stdout)
    assert doc["tolerance_kgf"] == 0.05 and doc["reference_u_rel"] == 0.002
    assert doc["excluded"] == []


def test_incomplete_compressions_are_listed_with_their_reason() -> None:
    from loadcomp.proto import loadcomp_pb2 as pb

    ok = pb.Peak(estimator="diff", cycle=5, step=0, cycle_in_step=5, counted=True,
                 reference_force_n=700.0, peak_force_n=701.0, raw_peak_force_n=720.0)
    bad = pb.Peak(estimator="diff", cycle=6, step=0, cycle_in_step=6, counted=False,
                  reference_force_n=700.0, peak_force_n=400.0, raw_peak_force_n=420.0,
                  incomplete=True, incomplete_reason="force gap")
    rep = build_report({"diff": [ok, bad]})
    assert rep.estimators["diff"].summary.n == 1  # the incomplete one is not counted
    assert [(e.cycle, e.reason) for e in rep.excluded] == [(6, "force gap")]


def test_the_studys_figures_from_the_reference_instruments(tmp_path: Path) -> None:
    """fig. 5.3: the fused estimate sits far closer to the accelerometer at its peaks than an
    EGM-only one; fig. 6.2: the robot's depth differs from the interferometer's by the arm's
    bending (sub-mm to mm), per counted compression; both in --json and as PNGs."""
    cfg = PipelineConfig.model_validate({})
    st = NodeSettings.from_config(cfg).with_estimators(
        [EstimatorConfig("kf_ss", "kf_ss"), EstimatorConfig("accel_kf", "accel_kf")])
    out = tmp_path / "sim.mcap"
    simulate(case_session("TA22-80mm-120cpm-40x", 5, cfg), cfg, st, output=out)
    doc = json.loads(loadcomp("report", str(out), "--json", "--study", "--plot",
                              str(tmp_path / "p")).stdout)
    sd = doc["study"]
    dev = sd["accel_dev_mm_s2"]
    assert dev["accel_kf"] < 0.5 * dev["kf_ss"], dev
    assert len(sd["depth_dev_mm"]) == doc["estimators"]["kf_ss"]["n"]
    assert 0.0 < abs(sd["depth_mean_dev_mm"]) < 3.0 and sd["depth_u95_mm"] < 0.5
    assert (tmp_path / "p" / "fig5_3_accel_deviation.png").stat().st_size > 1000
    assert (tmp_path / "p" / "fig6_2_depth_deviation.png").stat().st_size > 1000
    assert "study" not in json.loads(loadcomp("report", str(out), "--json").stdout)
