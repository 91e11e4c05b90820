"""`loadcomp simulate` → `loadcomp replay` → `loadcomp report`: live topics, determinism."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from loadcomp.analysis.report import peaks_from_forces, read_peaks
from loadcomp.processing.estimation import EstimatorConfig
from loadcomp.recording.mcapio import RecordingWriter
from loadcomp.recording.replay import replay
from loadcomp.recording.stored import iter_recorded, read_metadata, topics_of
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
    out: dict[str, list[tuple[int, bytes]]] = {}
    for r in iter_recorded(path):
        out.setdefault(r.topic, []).append((r.log_time, r.data))
    return out


def test_simulate_writes_the_live_topics(simulated: Path) -> None:
    topics = set(topics_of(simulated))
    for rel in ("robot/pose", "ft/wrench", "test/state", "sim/truth", "sim/epoch",
                "estimate/diff", "estimate/kf", "force/diff", "force/kf", "peak/diff",
                "peak/kf"):
        assert f"cell1/{rel}" in topics, rel
    meta = read_metadata(simulated)
    assert {"pipeline", "node", "simulate"} <= set(meta)


def test_replays_are_identical_and_reproduce_the_recorded_outputs(simulated: Path,
                                                                  tmp_path: Path) -> None:
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    loadcomp("replay", str(simulated), "--out", str(a), "-e", "diff", "-e", "kf")
    r = replay(simulated, b, estimators=None)
    assert r.late_forces == 0
    da, db, ds = _data(a), _data(b), _data(simulated)
    assert da == db  # two replays: the same message data
    assert da.keys() == ds.keys()
    for topic, msgs in ds.items():  # raw copied unchanged, derived reproduced exactly
        assert da[topic] == msgs, topic


def test_a_large_file_is_read_and_written_in_more_processes_with_the_same_bytes(
        simulated: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import loadcomp.recording.replay as replay_module

    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    replay(simulated, a)  # this small file: one process
    used: list[Path] = []
    real = replay_module.iter_columns_prefetched
    monkeypatch.setattr(replay_module, "iter_columns_prefetched",
                        lambda path, *args: used.append(Path(path)) or real(path, *args))
    monkeypatch.setattr(replay_module, "PARALLEL_MIN_BYTES", simulated.stat().st_size)
    replay(simulated, b)  # as large as the bound: read ahead and written in more processes
    assert used == [simulated]
    assert a.read_bytes() == b.read_bytes()
    encoded: list[object] = []
    real_window = replay_module.WriterProcess.write_window
    monkeypatch.setattr(replay_module.WriterProcess, "write_window",
                        lambda self, *args: encoded.append(args[0]) or real_window(self, *args))
    monkeypatch.setattr(replay_module, "ENCODE_THERE_MIN_BYTES", simulated.stat().st_size)
    c = tmp_path / "c.mcap"
    replay(simulated, c)  # and the node's outputs encoded in the writing process
    assert len(encoded) > 10
    assert a.read_bytes() == c.read_bytes()


def test_a_non_causal_estimator_is_replayed_and_labelled(simulated: Path, tmp_path: Path) -> None:
    out = tmp_path / "rts.mcap"
    replay(simulated, out, estimators=[EstimatorConfig("rts", "rts")])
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
    bare = tmp_path / "bare.mcap"
    with RecordingWriter(bare) as w:
        for name, data in read_metadata(simulated).items():
            w.metadata(name, data)
        for r in iter_recorded(simulated):
            cls = message_class(r.topic)
            if "/peak/" not in r.topic and cls is not None:
                w.write_raw(r.topic, cls.DESCRIPTOR, r.data, r.log_time)
    computed = peaks_from_forces(bare)
    recorded = read_peaks(simulated)
    assert {k: [p.SerializeToString() for p in v] for k, v in computed.items()} == \
        {k: [p.SerializeToString() for p in v] for k, v in recorded.items()}
    assert json.loads(loadcomp("report", str(bare), "--json").stdout)["estimators"] == \
        doc["estimators"]


def test_report_plots(simulated: Path, tmp_path: Path) -> None:
    loadcomp("report", str(simulated), "--plot", str(tmp_path / "fig"))
    assert {p.name for p in (tmp_path / "fig").iterdir()} == {
        "deviation.png", "force_vs_time.png",  # and the study's, from ref/accel and ref/depth:
        "fig5_3_accel_deviation.png", "fig6_2_depth_deviation.png"}


def test_estimators_chosen_on_the_command_line_take_the_calibration_files_delays_and_mode(
        simulated: Path, tmp_path: Path) -> None:
    """`simulate -e kf` and `replay -e arm` of a recording that ran without it: each gets the
    calibration file's delay (and arm mode), as the pipeline's own estimators do — not the
    estimator's default."""
    from loadcomp.recording.reading import recorded_calibration, settings_from_metadata

    cal = recorded_calibration(read_metadata(simulated))
    assert cal is not None  # the run's calibration file, recorded
    ran = {e.label: e for e in settings_from_metadata(read_metadata(simulated)).estimators}
    assert ran["kf"].delay_samples == cal.delays_samples["kf"]
    out = tmp_path / "rep.mcap"
    replay(simulated, out, estimators=[EstimatorConfig("arm", "arm"),
                                       EstimatorConfig("ldd", "ldd", (), 0.5)])
    got = {e.label: e for e in settings_from_metadata(read_metadata(out)).estimators}
    assert got["arm"].delay_samples == cal.delays_samples["arm"]
    assert dict(got["arm"].params) == {"f_hz": cal.arm.f_hz, "zeta": cal.arm.zeta}
    assert got["ldd"].delay_samples == 0.5  # one given stays
