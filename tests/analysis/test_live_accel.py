"""A live `loadcomp run` with the fusion estimator and without its accelerometer (accel_ingest
off): only the fusion is held back. (With it, the fusion's live run replayed value for value is in
:mod:`tests.analysis.test_live_replay`.)"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.recording.replay import replay
from loadcomp.recording.stored import payloads_by_topic
from tests.helpers import loadcomp, write_pipeline
from tests.live_runs import SHORT_SIM

pytestmark = pytest.mark.slow


def _same_streams(rec: dict[str, list[bytes]], rep: dict[str, list[bytes]], est: str) -> None:
    """The estimator's estimates, forces and peaks in both recordings, value for value."""
    for kind, cls in (("estimate", pb.Estimate), ("force", pb.Force), ("peak", pb.Peak)):
        topic = f"cell1/{kind}/{est}"
        a: list[Any] = [cls.FromString(b) for b in rec[topic]]
        b: list[Any] = [cls.FromString(x) for x in rep[topic]]
        assert len(a) == len(b) > 0 and a == b, topic


def test_a_live_run_without_its_accelerometer_holds_back_only_the_fusion(tmp_path: Path) -> None:
    """accel_kf deployed beside diff, accel_ingest off: the estimator logs the stream out and
    counts it in its diag, the fusion's peaks are all uncounted, and diff's estimates, forces
    and peaks are those of a replay of the recording with diff alone, value for value."""
    from loadcomp.recording.reading import settings_from_metadata
    from loadcomp.recording.stored import read_metadata

    cfg = write_pipeline(tmp_path, sim=SHORT_SIM,
                         services={"accel_ingest": {"enabled": False}},
                         estimator={"estimators": [{"name": "diff"}, {"name": "accel_kf"}]})
    live = tmp_path / "run.mcap"
    loadcomp("run", "--config", str(cfg), "--duration", "12", "--quiet", "--output", str(live),
             timeout=180)
    rec = payloads_by_topic(live)
    assert "cell1/ref/accel" not in rec
    log = (tmp_path / "run.logs" / "estimator.log").read_text()
    assert "side stream accel out" in log and "accel_kf flagged late" in log, log[-2000:]
    diag = [pb.Diag.FromString(b) for b in rec["cell1/diag/estimator"]]
    assert diag[-1].extra["side_out_poses"] > 1000
    fusion = [pb.Peak.FromString(b) for b in rec["cell1/peak/accel_kf"]]
    assert fusion and not any(p.counted for p in fusion)
    out = tmp_path / "diff.mcap"
    used = settings_from_metadata(read_metadata(live))  # diff as it ran live: its delay
    replay(live, out, estimators=[e for e in used.estimators if e.label == "diff"])
    rep = payloads_by_topic(out)
    _same_streams(rec, rep, "diff")
    assert sum(p.counted for p in (pb.Peak.FromString(b) for b in rec["cell1/peak/diff"])) > 0
    assert not any(pb.Force.FromString(b).late for b in rec["cell1/force/diff"])
