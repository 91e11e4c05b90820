"""The report: its tolerance and the reference's uncertainty from the recording's pipeline, U95
with the reference's share, excluded compressions listed with the reason."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import pytest

from loadcomp.analysis.free_air_ref import reference_from_recording
from loadcomp.analysis.report import build_report, read_peaks, report_file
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


@pytest.fixture(scope="module")
def free_runs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """Free-air runs of the recording's motion (50 mm / 100 cpm) and of another one."""
    cfg = PipelineConfig.model_validate({"peaks": {"tolerance_kgf": 0.05}})
    st = NodeSettings.from_config(cfg).with_estimators([EstimatorConfig("diff", "diff")])
    tmp = tmp_path_factory.mktemp("free")
    same, other = tmp / "free.mcap", tmp / "other.mcap"
    simulate(case_session("free-50mm-100cpm-35x", 11, cfg), cfg, st, output=same)
    simulate(case_session("free-80mm-120cpm-35x", 12, cfg), cfg, st, output=other)
    return same, other


def test_a_free_air_run_of_the_same_motion_is_subtracted(recording: Path,
                                                         free_runs: tuple[Path, Path],
                                                         tmp_path: Path) -> None:
    free, other = free_runs
    ref = reference_from_recording(free)
    assert [(m.depth_mm, m.rate_cpm, m.peaks) for m in ref.motions] == [(50.0, 100.0, 30)]
    measured, alone = report_file(recording), report_file(free)
    both = report_file(recording, free_air=ref)
    for name, before, after, b in (
            ("none", measured.uncompensated, both.uncompensated, alone.uncompensated),
            ("diff", measured.estimators["diff"], both.estimators["diff"],
             alone.estimators["diff"])):
        s, a, r = before.summary, after.summary, b.summary
        assert s.mean_dev_n is not None and r.mean_dev_n is not None and a.mean_dev_n is not None
        assert ref.motions[0].mean_dev_n[name] == pytest.approx(r.mean_dev_n)  # its own report
        assert a.mean_dev_n == pytest.approx(s.mean_dev_n - r.mean_dev_n), name
        assert s.u95_n is not None and r.u95_n is not None
        assert a.u95_n == pytest.approx(math.hypot(s.u95_n, r.u95_n))  # independent runs
    assert both.free_air_reference == ref.describe()
    # the same through the reference file, and through the recording, from the command line
    table = tmp_path / "cell1.free-air.yaml"
    loadcomp("free-air-reference", str(free), "--out", str(table))
    only = json.loads(loadcomp("free-air-reference", str(free), "-e", "diff", "--json").stdout)
    assert set(only["motions"][0]["mean_dev_n"]) == {"diff", "none"}
    unknown = loadcomp("free-air-reference", str(free), "-e", "kf", check=False)
    assert unknown.returncode == 2 and "no peaks of kf" in unknown.stderr
    for given in (table, free):
        doc = json.loads(loadcomp("report", str(recording), "--json", "--free-air-reference",
                                  str(given)).stdout)
        assert doc["free_air_reference"]["source"] == ref.source
        assert doc["estimators"]["diff"]["mean_dev_kgf"] == pytest.approx(
            both.estimators["diff"].summary.mean_dev_kgf)
    bad = loadcomp("report", str(free), "--free-air-reference", str(recording), check=False)
    assert bad.returncode == 1 and "not a free-air run" in bad.stdout + bad.stderr
    wrong = loadcomp("report", str(recording), "--free-air-reference", str(other), check=False)
    assert wrong.returncode == 1
    said = " ".join((wrong.stdout + wrong.stderr).split())
    assert "has no run of 50 mm / 100 cpm" in said and "it has 80 mm / 120 cpm" in said, said


def test_a_run_made_with_a_reference_carries_corrected_peaks_and_reports_with_it(
        recording: Path, free_runs: tuple[Path, Path], tmp_path: Path) -> None:
    """peaks.free_air_reference: the node's peaks carry the corrected forces, the recording
    keeps the table (replay and report need no file), and the report applies it unless told."""
    ref = reference_from_recording(free_runs[0])
    cfg = PipelineConfig.model_validate({"peaks": {"tolerance_kgf": 0.05,
                                                   "reference_u_rel": 0.002}})
    st = replace(NodeSettings.from_config(cfg).with_estimators([EstimatorConfig("diff", "diff")]),
                 free_air_reference=ref)
    out = tmp_path / "with-ref.mcap"
    simulate(case_session("TA22-50mm-100cpm-35x", 4, cfg), cfg, st, output=out)
    peaks = [p for p in read_peaks(out)["diff"] if p.counted]
    (m,) = ref.motions
    assert peaks and all(p.free_air_corrected_force_n == pytest.approx(
        p.peak_force_n - m.mean_dev_n["diff"]) for p in peaks)
    assert all(p.free_air_corrected_raw_force_n == pytest.approx(
        p.raw_peak_force_n - m.mean_dev_n["none"]) for p in peaks)
    auto = report_file(out)
    assert auto.free_air_reference == ref.describe()
    assert auto.estimators["diff"].summary == report_file(out, free_air=ref).estimators[
        "diff"].summary
    mean = sum(p.free_air_corrected_force_n - p.reference_force_n for p in peaks) / len(peaks)
    assert auto.estimators["diff"].summary.mean_dev_n == pytest.approx(mean)
    as_measured = report_file(out, recorded_free_air=False)
    assert as_measured.free_air_reference is None
    assert as_measured.estimators["diff"].summary == report_file(recording).estimators[
        "diff"].summary  # the same run (seed) without the reference
    doc = json.loads(loadcomp("report", str(out), "--json",
                              "--without-free-air-reference").stdout)
    assert "free_air_reference" not in doc
