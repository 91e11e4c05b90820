"""`loadcomp simulate` → `loadcomp replay` → `loadcomp report`: live topics, determinism."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from loadcomp.analysis.report import peaks_from_forces, read_peaks
from loadcomp.processing.estimation import EstimatorConfig
from loadcomp.recording.replay import FastWriter, raw_records, read_file, replay
from loadcomp.runtime.topics import message_class
from tests.helpers import loadcomp

CASE = "TA22-50mm-120cpm-8x"


@pytest.fixture(scope="module")
def simulated(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("sim") / "sim.mcap"
    proc = loadcomp("simulate", "--case", CASE, "--out", str(out), "--seed", "2", "-e", "diff",
                    "-e", "kf", "--calibrate", "--json")
    doc = json.loads(proc.stdout)
    assert set(doc["estimators"]) == {"diff", "kf"}
    assert doc["estimators"]["diff"]["n"] > 0
    return out


def _data(path: Path) -> dict[str, list[tuple[int, bytes]]]:
    src = read_file(path)
    return {t: [(int(c.log_time[i]), c.payload(i)) for i in range(len(c))]
            for t, c in src.channels.items()}


def test_simulate_writes_the_live_topics(simulated: Path) -> None:
    topics = set(read_file(simulated).channels)
    for rel in ("robot/pose", "ft/wrench", "test/state", "sim/truth", "sim/epoch",
                "estimate/diff", "estimate/kf", "force/diff", "force/kf", "peak/diff",
                "peak/kf"):
        assert f"cell1/{rel}" in topics, rel
    meta = read_file(simulated).metadata
    assert {"pipeline", "node", "simulate"} <= set(meta)


def test_replays_are_identical_and_reproduce_the_recorded_outputs(simulated: Path,
                                                                  tmp_path: Path) -> None:
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    loadcomp("replay", str(simulated), "--out", str(a), "-e", "diff", "-e", "kf")
    r = replay(simulated, b, estimators=None)
    assert r.engine == "batch" and r.late_forces == 0
    da, db, ds = _data(a), _data(b), _data(simulated)
    assert da == db  # two replays: the same message data
    for topic, msgs in ds.items():  # raw copied unchanged, derived reproduced exactly
        assert da[topic] == msgs, topic
    s = tmp_path / "s.mcap"
    replay(simulated, s, engine="stream")
    assert _data(s) == da


def test_a_non_causal_estimator_is_replayed_and_labelled(simulated: Path, tmp_path: Path) -> None:
    out = tmp_path / "rts.mcap"
    r = replay(simulated, out, estimators=[EstimatorConfig("rts", "rts")])
    assert r.engine == "batch"
    peaks = read_peaks(out)["rts"]
    assert peaks and not any(p.causal for p in peaks)


def test_report_from_peaks_and_from_forces(simulated: Path, tmp_path: Path) -> None:
    doc = json.loads(loadcomp("report", str(simulated), "--json").stdout)
    assert set(doc) >= {"uncompensated", "estimators"}
    for v in doc["estimators"].values():
        assert set(v) >= {"n", "mean_dev_n", "mean_dev_kgf", "mean_dev_pct", "u95_n", "pass"}
        # compensation reduces the error (on the cell with the real dynamics it does not yet
        # reach ±0.4 kgf: the next issue)
        assert abs(v["mean_dev_kgf"]) < abs(doc["uncompensated"]["mean_dev_kgf"])
    assert doc["uncompensated"]["pass"] is False
    # the same recording without its peak channels: the report computes them from the forces
    src = read_file(simulated)
    stripped = [c for t, c in src.channels.items() if "/peak/" not in t]
    bare = tmp_path / "bare.mcap"
    w = FastWriter(bare)
    for c in stripped:
        cls = message_class(c.topic)
        assert cls is not None
        w.channel(c.topic, cls.DESCRIPTOR, c.channel_id)
    for name, data in src.metadata.items():
        w.metadata(name, data)
    w.write_records(*raw_records(stripped))
    w.finish()
    computed = peaks_from_forces(bare)
    recorded = read_peaks(simulated)
    assert {k: [p.SerializeToString() for p in v] for k, v in computed.items()} == \
        {k: [p.SerializeToString() for p in v] for k, v in recorded.items()}
    assert json.loads(loadcomp("report", str(bare), "--json").stdout)["estimators"] == \
        doc["estimators"]


def test_report_plots(simulated: Path, tmp_path: Path) -> None:
    loadcomp("report", str(simulated), "--plot", str(tmp_path / "fig"))
    assert {p.name for p in (tmp_path / "fig").iterdir()} == {"deviation.png",
                                                             "force_vs_time.png"}
