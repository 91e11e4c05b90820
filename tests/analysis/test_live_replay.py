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
CALIBRATION = {"calibration": str(ROOT / "cell1.calibration.yaml")}  # cascade de-filter, the
# identified EGM period, the arm mode: what the replay must take from the recording


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("live")
    cfg = write_pipeline(tmp, sim=SHORT_SIM, estimator=ESTIMATORS, compensator=CALIBRATION)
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
