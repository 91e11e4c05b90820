"""A live `loadcomp run` (every service its own process) replayed offline: the same numbers.

The live estimator and compensator pair samples by timestamps only and wait (bounded) for what
they need, so replaying the recording with the estimators and parameters used live gives the
recorded estimates, compensated forces and peaks value for value — the fusion's too, with the
tool accelerometer's readings as accel_ingest published them; on an idle machine no force sample
hits the bound.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from loadcomp.processing.free_air import FreeAirReference, MotionReference
from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.recording.replay import replay
from loadcomp.recording.stored import payloads_by_topic
from tests.helpers import ROOT, write_pipeline
from tests.live_runs import SHORT_SIM

# the EGM-only kinds and the fusions, which take the tool accelerometer from accel_ingest (on in
# the default pipeline) as a side input (accel_kfl also keeps its posteriors across calls)
FUSIONS = ("accel_kf", "accel_kfl")
ESTIMATORS = {"estimators": [{"name": "diff"}, {"name": "kf"}, {"name": "arm"},
                             *({"name": n} for n in FUSIONS)]}
# the calibration file: the cascade de-filter, the identified EGM period, the arm mode, which the
# replay must take from the recording. The bound: five estimators on a slow machine state (an
# empty 10 M loop at 0.6 s) left the estimator over 2 × 200 ms behind, 1869 samples hit the
# default bound, and a sample decided that way takes what had arrived, which a replay cannot know.
# The claim is about samples paired by timestamps: a wide bound keeps the machine's speed out of it
CALIBRATION = {"calibration": str(ROOT / "cell1.calibration.yaml"), "bound_ms": 1000.0}
# a free-air reference of the run's motion for the EGM-only kinds (not the fusions: their peaks
# stay uncorrected), which the replay must take from the recording too, the file gone by then
FREE_AIR = FreeAirReference("free.mcap sha256:0", (MotionReference(
    50.0, 120.0, 30, {"diff": 3.0, "kf": -2.0, "arm": 1.5, "none": -60.0},
    {"diff": 0.2, "kf": 0.2, "arm": 0.2, "none": 0.3}),))


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("live")
    FREE_AIR.dump(tmp / "cell1.free-air.yaml")
    cfg = write_pipeline(tmp, sim=SHORT_SIM, estimator=ESTIMATORS, compensator=CALIBRATION,
                         peaks={"free_air_reference": "cell1.free-air.yaml"})
    out = tmp / "run.mcap"
    proc = subprocess.run(
        [sys.executable, "-m", "loadcomp.commands.cli", "run", "--config", str(cfg),
         "--duration", "12", "--quiet", "--output", str(out)],
        capture_output=True, text=True, timeout=180, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    return out


def _decoded(path: Path, kind: str) -> dict[str, list[bytes]]:
    return {t: v for t, v in payloads_by_topic(path).items() if t.split("/")[1] == kind}


def test_replay_reproduces_the_live_estimates_forces_and_peaks(live: Path,
                                                               tmp_path: Path) -> None:
    forces = _decoded(live, "force")
    assert set(forces) == {f"cell1/force/{e}" for e in ("diff", "kf", "arm", *FUSIONS)}
    late = sum(pb.Force.FromString(b).late for v in forces.values() for b in v)
    assert late == 0, f"{late} force samples hit the bound on this machine"
    assert all(pb.Force.FromString(v[-1]).tared for v in forces.values())
    assert len(payloads_by_topic(live, ["cell1/ref/accel"]).get("cell1/ref/accel", [])) > 800
    from loadcomp.recording.reading import settings_from_metadata
    from loadcomp.recording.stored import read_metadata

    meta = read_metadata(live)
    assert meta["calibration"]["file_sha256"]  # which calibration the run used
    assert settings_from_metadata(meta).calibration.filter_stages == 2
    (live.parent / "cell1.free-air.yaml").unlink()  # the recording's copy is what counts
    assert settings_from_metadata(meta).free_air_reference == FREE_AIR
    out = tmp_path / "replayed.mcap"
    res = replay(live, out)
    assert res.estimators == ["diff", "kf", "arm", *FUSIONS]
    for kind in ("estimate", "force", "peak"):
        rec, rep = _decoded(live, kind), _decoded(out, kind)
        assert rec.keys() == rep.keys(), kind
        for topic in rec:
            cls: Any = {"estimate": pb.Estimate, "force": pb.Force, "peak": pb.Peak}[kind]
            a = [cls.FromString(b) for b in rec[topic]]
            b = [cls.FromString(x) for x in rep[topic]]
            assert len(a) == len(b) > 0, topic
            assert a == b, topic  # value for value
    assert len(_decoded(live, "peak")["cell1/peak/diff"]) == 10
    peaks = {t.rsplit("/", 1)[1]: [pb.Peak.FromString(b) for b in v]
             for t, v in _decoded(live, "peak").items()}
    for name, dev in FREE_AIR.motions[0].mean_dev_n.items():
        if name != "none":  # every peak of the test's motion, settled or not (steps ≥ 0)
            steps = [p for p in peaks[name] if p.step >= 0]
            assert len(steps) >= 5, name
            for p in steps:
                assert p.free_air_corrected_force_n == p.peak_force_n - dev
                assert p.free_air_corrected_raw_force_n == p.raw_peak_force_n + 60.0
    for name in FUSIONS:
        assert not any(p.HasField("free_air_corrected_force_n") for p in peaks[name])
    uncorrected = sum(not p.HasField("free_air_corrected_force_n")
                      for v in peaks.values() for p in v)
    assert uncorrected >= 2 * 10  # the fusions', and the approach's (not the test's motion)
    diag = [pb.Diag.FromString(b) for b in payloads_by_topic(
        live, ["cell1/diag/compensator"])["cell1/diag/compensator"]]
    assert diag[-1].extra["free_air_uncorrected"] == uncorrected
    from loadcomp.analysis.report import report_file

    rep = report_file(live)  # less the run's reference; the fusions it lacks as measured
    assert {n: r.corrected for n, r in rep.estimators.items()} == {
        "diff": True, "kf": True, "arm": True, **{n: False for n in FUSIONS}}
    assert rep.estimators["accel_kf"].summary == report_file(
        live, recorded_free_air=False).estimators["accel_kf"].summary
