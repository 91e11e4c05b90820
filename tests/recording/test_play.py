"""``loadcomp play``: a recording published back onto Zenoh (router process + recorder process)
arrives complete, in order, with its payload bytes and log times; bad input is refused."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

import pytest
from mcap.reader import make_reader

from loadcomp.recording.play import PlayError, play, select_topics
from loadcomp.runtime.config import parse_config
from tests.helpers import loadcomp
from tests.recording.conftest import write_synthetic
from tests.services.cellproc import Cell


def _by_topic(path: Path) -> dict[str, list[tuple[int, bytes]]]:
    out: dict[str, list[tuple[int, bytes]]] = defaultdict(list)
    with open(path, "rb") as f:
        for _s, c, m in make_reader(f).iter_messages(log_time_order=False):
            out[c.topic].append((m.log_time, m.data))
    return out


def test_play_into_a_live_recorder_reproduces_the_recording(
    cell_factory: Callable[..., Cell], tmp_path: Path
) -> None:
    src = tmp_path / "small.mcap"
    write_synthetic(src, 1.5)
    cell = cell_factory()
    got_path = cell.tmp / "replayed.mcap"
    cell.start("recorder", "--output", str(got_path))
    proc = loadcomp("play", str(src), "--rate", "2", "--config", str(cell.path), timeout=60)
    assert "done:" in proc.stdout
    assert cell.stop("recorder") == 0
    want, got = _by_topic(src), _by_topic(got_path)
    for topic, msgs in want.items():
        # same payload bytes, same log times (the recorder takes recv_time_ns / the log stamp),
        # in the recorded order: nothing lost, nothing reordered on the way through Zenoh
        assert got[topic] == msgs, topic
    extra = set(got) - set(want)
    assert extra <= {cell.key("diag", "recorder"), cell.key("diag", "router"),
                     cell.key("log", "recorder")}, extra
    assert f"{sum(len(v) for v in want.values())} messages" in proc.stdout


def test_topic_selection_and_bad_input(tmp_path: Path) -> None:
    topics = ["cell1/robot/pose", "cell1/force/diff", "cell1/force/kf", "cell1/diag/egm_ingest"]
    assert select_topics(topics, None) == sorted(topics)
    assert select_topics(topics, ["robot/pose"]) == ["cell1/robot/pose"]
    assert select_topics(topics, ["force/*", "cell1/diag/**"]) == [
        "cell1/diag/egm_ingest", "cell1/force/diff", "cell1/force/kf"]
    with pytest.raises(PlayError, match="no topic of the recording matches"):
        select_topics(topics, ["wrench"])
    with pytest.raises(PlayError, match="not a valid key expression"):
        select_topics(topics, ["a//b"])
    cfg = parse_config({})
    src = tmp_path / "cut.mcap"
    write_synthetic(src, 0.3, finish=False)  # a killed recorder's file
    with pytest.raises(PlayError, match="loadcomp recover"):
        play(src, cfg)
    with pytest.raises(PlayError, match="rate must be > 0"):
        play(src, cfg, rate=0)
    with pytest.raises(PlayError, match="No such file"):
        play(tmp_path / "missing.mcap", cfg)
    (tmp_path / "junk.mcap").write_text("junk")
    with pytest.raises(PlayError, match="not a readable MCAP"):
        play(tmp_path / "junk.mcap", cfg)
