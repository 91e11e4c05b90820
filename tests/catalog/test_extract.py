"""What the catalog reads of a recording: runs from TestStates, peaks per run, the verdict, the
calibration, the test object (pure functions, and a real simulated file)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from loadcomp.catalog.extract import (
    ResultFacts,
    Segment,
    calibration_of,
    object_under_test,
    read_recording,
    run_segments,
    split_peaks,
    verdict,
)
from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.runtime.config import PipelineConfig
from tests.catalog.conftest import simulated
from tests.helpers import ROOT, loadcomp


def ts(t: int, running: bool, run_id: str = "", step: int = -1, reachable: bool = True,
       depth: float = 50.0, rate: float = 100.0, count: int = 60) -> pb.TestState:
    return pb.TestState(recv_time_ns=t, running=running, run_id=run_id, step=step,
                        reachable=reachable, depth_mm=depth, rate_cpm=rate, count=count)


def test_segments_two_runs_steps_and_an_unreachable_controller() -> None:
    states = [
        ts(1, False),
        ts(2, True, "r1"), ts(3, True, "r1", 0), ts(5, True, "r1", 1, depth=60, rate=120),
        ts(6, False, "r1", 1, reachable=False),  # controller away: not the end
        ts(7, True, "r1", 1, depth=60, rate=120), ts(9, False, "r1", 1),
        ts(10, False, "r1"),
        ts(11, True, "r2", 0, count=30), ts(12, True, "r2", 0, count=30),  # never ends
    ]
    segs = run_segments(states)
    assert [(s.run_id, s.start_ns, s.end_ns, s.ended) for s in segs] == [
        ("r1", 2, 9, True), ("r2", 11, 12, False)]
    r1 = segs[0].steps
    assert [(s.step, s.depth_mm, s.rate_cpm, s.start_ns, s.end_ns) for s in r1] == [
        (0, 50.0, 100.0, 3, 5), (1, 60.0, 120.0, 5, 9)]
    assert segs[1].steps[0].count == 30 and segs[1].steps[0].end_ns == 12


def test_a_new_run_id_while_running_ends_the_previous_run() -> None:
    segs = run_segments([ts(1, True, "a", 0), ts(2, True, "b", 0), ts(3, False, "b")])
    assert [(s.run_id, s.ended, s.end_ns) for s in segs] == [("a", False, 2), ("b", True, 3)]


def test_peaks_split_by_time_between_runs() -> None:
    segs = [Segment("a", 100, 200, True, []), Segment("b", 300, 400, True, [])]
    peaks = {"kf": [pb.Peak(cycle=1, time_ns=150), pb.Peak(cycle=2, time_ns=350),
                    pb.Peak(cycle=3, time_ns=50)]}
    a, b = split_peaks(peaks, segs)
    assert [p.cycle for p in a["kf"]] == [1, 3] and [p.cycle for p in b["kf"]] == [2]
    (only,) = split_peaks(peaks, segs[:1])  # one run: every peak, whatever its time
    assert len(only["kf"]) == 3


def _res(stream: str, passed: bool | None, step: int | None = None) -> ResultFacts:
    return ResultFacts(step, stream, {"pass": passed}, 0, {})


def test_verdict_every_estimator_every_step_and_not_the_baseline() -> None:
    assert verdict([_res("uncompensated", False), _res("kf", True), _res("kf", True, 0)])
    assert verdict([_res("kf", True), _res("kf", False, 1)]) is False
    assert verdict([_res("uncompensated", False), _res("kf", None)]) is None


def test_calibration_from_the_pipeline_and_from_a_csv_file() -> None:
    cfg = PipelineConfig.model_validate({"compensator": {"gain": 1.0056}}).model_dump(mode="json")
    cal = calibration_of(cfg)
    assert cal.provenance == "pipeline compensator: gain" and cal.file is None
    assert cal.content["gain"] == 1.0056
    assert calibration_of(cfg).sha256 == cal.sha256  # content-addressed
    csv = ROOT / "tests" / "data" / "spring_rate_ta22.csv"
    with_file = calibration_of({"compensator": {"calibration_csv": str(csv)}})
    assert with_file.file == str(csv) and with_file.file_sha256 is not None
    assert len(with_file.file_sha256) == 64 and with_file.sha256 != cal.sha256
    gone = calibration_of({"compensator": {"calibration_csv": "/nonexistent/cal.csv"}})
    assert gone.file_sha256 is None and "calibration_csv" in gone.provenance


def test_test_object_from_the_catalog_section_else_the_simulator() -> None:
    sim = PipelineConfig.model_validate({"sim": {"test_object": "TA48"}})
    assert object_under_test(sim) == "TA48"
    assert object_under_test(PipelineConfig.model_validate(
        {"sim": {"test_object": "TA48"}, "catalog": {"test_object": "Little Anne"}})) \
        == "Little Anne"
    real = {"sim": {"test_object": "TA48"},
            "services": {"robot_sim": {"enabled": False}, "netft_sim": {"enabled": False}}}
    assert object_under_test(PipelineConfig.model_validate(real)) is None


def test_a_simulated_recording(recordings: dict[str, Path]) -> None:
    e = read_recording(recordings["two_steps"])
    assert not e.recording.damaged and e.recording.role == "simulated"
    (run,) = e.runs
    assert run.ended and run.origin == "simulated" and run.test_object == "TA22"
    assert [(s.step, s.depth_mm, s.rate_cpm, s.count) for s in run.steps] == [
        (0, 50.0, 100.0, 34), (1, 60.0, 120.0, 34)]
    scopes = {(r.step, r.stream) for r in run.results}
    assert scopes == {(s, n) for s in (None, 0, 1) for n in ("uncompensated", "diff")}
    per_step = {r.step: r for r in run.results if r.stream == "diff"}
    peaks = run.peaks["diff"]
    for st in (0, 1):  # each step's table is the report of that step's compressions alone
        mine = [p for p in peaks if p.step == st]
        assert per_step[st].summary["n"] == sum(p.counted for p in mine) > 20
        assert per_step[st].excluded == sum(not p.counted for p in mine) > 0
        assert per_step[st].excluded_reasons == {"settling": per_step[st].excluded}
    assert per_step[None].summary["n"] == per_step[0].summary["n"] + per_step[1].summary["n"]
    assert per_step[None].excluded == len(peaks) - per_step[None].summary["n"]
    assert run.estimators == [{"name": "diff", "params": {}, "delay_samples": None}]
    assert json.loads(run.config_json or "{}")["cell"] == "cell1"


def test_a_run_with_a_free_air_reference_is_catalogued_less_it(
        recordings: dict[str, Path], tmp_path: Path) -> None:
    """As ``loadcomp report`` gives it: each stream less the run's recorded reference; a run
    with a motion the reference lacks is catalogued as measured, with a note saying why."""
    from loadcomp.processing.free_air import FreeAirReference, MotionReference

    ref = FreeAirReference("free.mcap sha256:0", (MotionReference(
        50.0, 100.0, 30, {"diff": 2.0, "none": -50.0}, {"diff": 0.5, "none": 0.5}),))
    ref.dump(tmp_path / "ref.yaml")
    peaks = {"free_air_reference": str(tmp_path / "ref.yaml"), "tolerance_kgf": 5.0}
    (run,) = read_recording(simulated(tmp_path / "with.mcap", peaks=peaks)).runs
    (plain,) = read_recording(recordings["ta22"]).runs  # the same seed, no reference
    whole = {r.stream: r.summary for r in run.results if r.step is None}
    before = {r.stream: r.summary for r in plain.results if r.step is None}
    assert whole["diff"]["mean_dev_n"] == pytest.approx(before["diff"]["mean_dev_n"] - 2.0)
    assert whole["uncompensated"]["mean_dev_n"] == pytest.approx(
        before["uncompensated"]["mean_dev_n"] + 50.0)
    assert whole["diff"]["free_air_corrected"] is True
    two = simulated(tmp_path / "two.mcap", seed=3, peaks=peaks, procedure=[
        {"depth_mm": 50, "rate_cpm": 100, "count": 34},
        {"depth_mm": 60, "rate_cpm": 120, "count": 34}])
    entry = read_recording(two)
    assert any("results as measured" in n and "60 mm / 120 cpm" in n for n in entry.notes)
    assert "free_air_corrected" not in entry.runs[0].results[0].summary
    refused = loadcomp("report", str(two), check=False)  # the report refuses, and says the way out
    said = " ".join(refused.stderr.split())
    assert refused.returncode == 1 and "60 mm / 120 cpm" in said, said
    assert "--without-free-air-reference" in said
    assert loadcomp("report", str(two), "--without-free-air-reference").returncode == 0
