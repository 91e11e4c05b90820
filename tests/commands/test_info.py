"""``loadcomp info``: the summary of a recording, with a rate only where one means something."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.recording.mcapio import RecordingWriter
from tests.helpers import loadcomp

T0 = 1_800_000_000_000_000_000
MS = 1_000_000


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Poses at 250 Hz for 1 s, a burst of 3 test states within 0.8 ms, 12 peaks in 0.5 s."""
    path = tmp_path_factory.mktemp("info") / "small.mcap"
    w = RecordingWriter(path)
    w.metadata("pipeline", {"config_json": "{}"})
    for i in range(251):
        w.write("cell1/robot/pose", pb.Pose(seq=i, recv_time_ns=T0 + 4 * MS * i), T0 + 4 * MS * i)
    for i in range(3):
        t = T0 + 100 * MS + 400_000 * i
        w.write("cell1/test/state", pb.TestState(seq=i, recv_time_ns=t), t)
    for i in range(12):
        t = T0 + 200 * MS + 45 * MS * i
        w.write("cell1/peak/diff", pb.Peak(cycle=i, recv_time_ns=t), t)
    w.finish()
    return path


def test_text(recording: Path) -> None:
    out = loadcomp("info", str(recording)).stdout
    rows = {line.split()[0]: line.split() for line in out.splitlines()
            if line.strip().startswith("cell1/")}
    assert rows["cell1/robot/pose"][2:] == ["251", "250.00"]  # 250 intervals of 4 ms
    assert rows["cell1/test/state"][2:] == ["3", "—"]  # not 2500 Hz: a burst has no rate
    assert rows["cell1/peak/diff"][2:] == ["12", "—"]  # 0.5 s: too short for a rate
    assert "no rate for a channel of fewer than 10 messages or spanning less than 1 s" in out
    assert "messages:  266" in out and "duration:  1.000 s" in out and "metadata:  pipeline" in out


def test_json(recording: Path) -> None:
    doc = json.loads(loadcomp("info", str(recording), "--json").stdout)
    ch = {c["topic"]: c for c in doc["channels"]}
    assert ch["cell1/robot/pose"]["rate_hz"] == pytest.approx(250.0)
    assert "rate_note" not in ch["cell1/robot/pose"]
    state = ch["cell1/test/state"]
    assert state["rate_hz"] is None and state["count"] == 3
    assert state["span_s"] == pytest.approx(0.0008)
    assert state["rate_note"].startswith("3 messages in 0.8 ms: no rate under 10 messages")
    assert ch["cell1/peak/diff"]["rate_hz"] is None
    assert (doc["messages"], doc["metadata"], doc["chunks"]) == (266, ["pipeline"], 1)
    assert doc["channels"][0]["schema"] == "loadcomp.Peak"  # sorted by topic


def test_bad_input(recording: Path, tmp_path: Path) -> None:
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(recording.read_bytes()[:-200])  # no summary, as a killed recorder leaves it
    proc = loadcomp("info", str(cut), check=False)
    assert proc.returncode == 1 and "loadcomp recover" in " ".join(proc.stderr.split())
    missing = loadcomp("info", str(tmp_path / "none.mcap"), check=False)
    assert missing.returncode == 1 and "none.mcap" in missing.stderr
