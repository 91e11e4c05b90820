"""The recorder's file logic without sockets: per-run files, no overwrite, periodic checkpoints that
survive a kill, and write errors (unwritable folder, disk full) that are reported, counted and
retried instead of crashing. Time is injected (no wall clock)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.recording.recorder import Recorder, continuation, run_file_name
from loadcomp.recording.recover import recover
from loadcomp.runtime.config import PipelineConfig, parse_config
from loadcomp.runtime.diag import DiagCounters
from tests.recording.conftest import T0_NS, synthetic_messages


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def mono(self) -> float:
        return self.t

    def wall(self) -> int:
        return T0_NS + int(self.t * 1e9)


def _cfg(**recorder: Any) -> PipelineConfig:
    return parse_config({"recorder": {"flush_s": 0.25, "retry_s": 1.0, "fsync": False, **recorder}})


def _feed(rec: Recorder, clock: Clock, msgs: list[tuple[str, Any, int]]) -> None:
    for topic, msg, t in msgs:
        clock.t = (t - T0_NS) / 1e9
        rec.on_message(topic, msg.SerializeToString())
        rec.tick()


def _decoded(path: Path) -> list[tuple[str, int, Any]]:
    """Every message via mcap-protobuf-support's decoder (schemas from the file only)."""
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [(c.topic, m.log_time, d) for _s, c, m, d in reader.iter_decoded_messages()]


def test_one_file_per_run_with_preroll_and_an_idle_session_file(tmp_path: Path) -> None:
    cfg, clock, diag = _cfg(split_runs=True, preroll_s=0.3), Clock(), DiagCounters()
    rec = Recorder(cfg, tmp_path / "session.mcap", diag, wall=clock.wall, mono=clock.mono)
    msgs = synthetic_messages(2.0)
    _feed(rec, clock, msgs)
    end = T0_NS + 2_000_000_000
    after = [("cell1/robot/pose", pb.Pose(seq=9000 + i, recv_time_ns=end + i * 4_000_000),
              end + i * 4_000_000) for i in range(1, 11)]
    _feed(rec, clock, after)
    rec.close()
    run_file = tmp_path / "cell1-20270115T080000Z.mcap"
    files = sorted(p.name for p in tmp_path.glob("*.mcap"))
    assert files == [run_file.name, "session.mcap"], files
    run = _decoded(run_file)
    session = _decoded(tmp_path / "session.mcap")
    rise = T0_NS + 500_000_000
    states = [d for topic, _, d in run if topic == "cell1/test/state"]
    assert states[0].running and not states[-1].running  # from the rise to the fall
    first_pose = min(t for topic, t, _ in run if topic == "cell1/robot/pose")
    assert rise - 300_000_000 <= first_pose < rise - 290_000_000  # the 0.3 s pre-roll
    # between runs the session file has the data (before the rise, after the fall); all states
    session_poses = [t for topic, t, _ in session if topic == "cell1/robot/pose"]
    assert [t for t in session_poses if t > rise] == [t for _, _, t in after]
    assert not [t for topic, t, _ in run if topic == "cell1/robot/pose" and t > end]
    assert len([1 for topic, _, _ in session if topic == "cell1/test/state"]) == 2
    assert {topic for topic, _, _ in run} >= {"cell1/log/egm_ingest", "cell1/ft/wrench"}
    assert diag.received == len(msgs) + len(after) and diag.state == "ok"
    with open(run_file, "rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    assert meta["recording"]["run_id"] == "cell1-20270115T080000Z"
    assert "config_json" in meta["pipeline"]


def test_run_file_names() -> None:
    start = T0_NS  # 2027-01-15T08:00:00Z
    assert run_file_name("cell1-20270115T080000Z", start) == "cell1-20270115T080000Z.mcap"
    assert run_file_name("TA22 / 50mm", start) == "TA22___50mm-20270115T080000Z.mcap"
    assert run_file_name("../../etc/passwd", start).startswith("etc_passwd")
    assert continuation(Path("a/run.mcap"), 2) == Path("a/run.2.mcap")


def test_an_existing_file_is_never_overwritten(tmp_path: Path) -> None:
    out = tmp_path / "run.mcap"
    out.write_bytes(b"an earlier recorder's data")
    clock, diag = Clock(), DiagCounters()
    rec = Recorder(_cfg(), out, diag, wall=clock.wall, mono=clock.mono)
    _feed(rec, clock, synthetic_messages(0.2))
    rec.close()
    assert out.read_bytes() == b"an earlier recorder's data"
    assert len(_decoded(tmp_path / "run.1.mcap")) == len(synthetic_messages(0.2))


def test_checkpoints_make_a_killed_file_recoverable(tmp_path: Path) -> None:
    """Every flush_s the chunk is closed and written: the file as it is on disk mid-run (a SIGKILL
    now) recovers to everything up to the last checkpoint."""
    clock, diag = Clock(), DiagCounters()
    out = tmp_path / "live.mcap"
    rec = Recorder(_cfg(flush_s=0.25), out, diag, wall=clock.wall, mono=clock.mono)
    msgs = synthetic_messages(1.6)
    _feed(rec, clock, msgs)
    snapshot = tmp_path / "killed.mcap"
    snapshot.write_bytes(out.read_bytes())  # what a SIGKILL would leave
    report = recover(snapshot)
    last = max(t for _, _, t in msgs)
    assert report.messages > 0.8 * len(msgs)
    assert report.last_ns is not None and last - report.last_ns <= 260_000_000  # ≤ flush_s lost
    rec.close()


def test_unwritable_folder_is_an_error_then_recording_resumes(tmp_path: Path) -> None:
    blocker = tmp_path / "blocker"
    blocker.write_text("a file where the folder should be")
    clock, diag = Clock(), DiagCounters()
    rec = Recorder(_cfg(), blocker / "rec" / "run.mcap", diag, wall=clock.wall, mono=clock.mono)
    assert rec.session is not None and not rec.session.open()
    assert diag.state == "error" and "cannot write" in diag.last_error
    assert str(blocker) in diag.last_error and "Not a directory" in diag.last_error
    msgs = synthetic_messages(0.5)
    _feed(rec, clock, msgs[:100])
    assert rec.unwritten() == 100 and diag.extra["unwritten"] == 100
    blocker.unlink()  # the operator fixes the folder
    clock.t += 1.0  # the next retry
    _feed(rec, clock, [(t, m, T0_NS + int(clock.t * 1e9)) for t, m, _ in msgs[100:]])
    assert diag.state == "ok" and "Not a directory" in diag.last_error  # the cause stays visible
    rec.close()
    got = _decoded(blocker / "rec" / "run.mcap")
    assert len(got) == len(msgs) - 100
    assert rec.unwritten() == 100


def test_disk_full_is_an_error_and_counted(tmp_path: Path) -> None:
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full")
    out = tmp_path / "run.mcap"
    out.symlink_to("/dev/full")  # every write: ENOSPC
    clock, diag = Clock(), DiagCounters()
    rec = Recorder(_cfg(), out, diag, wall=clock.wall, mono=clock.mono)
    msgs = synthetic_messages(0.5)
    _feed(rec, clock, msgs[:50])
    assert diag.state == "error" and "No space left on device" in diag.last_error
    assert rec.unwritten() == 50 and diag.extra["write_errors"] >= 1
    clock.t += 1.0  # retry: a new file beside it (here it has room)
    _feed(rec, clock, [(t, m, T0_NS + int(clock.t * 1e9)) for t, m, _ in msgs[50:]])
    rec.close()
    assert len(_decoded(tmp_path / "run.1.mcap")) == len(msgs) - 50


def test_bad_payloads_are_counted_not_fatal(tmp_path: Path) -> None:
    clock, diag = Clock(), DiagCounters()
    rec = Recorder(_cfg(), tmp_path / "r.mcap", diag, wall=clock.wall, mono=clock.mono)
    rec.on_message("cell1/robot/pose", b"\xff\xff\xff")
    rec.on_message("cell1/no/such/topic", b"")
    rec.close()
    assert diag.malformed == 1 and diag.rejected == 1 and "cell1/robot/pose" in diag.last_error


def test_every_new_file_starts_with_the_latched_state(tmp_path: Path) -> None:
    """A run file starts with the last TestState and epoch at their original times, though both
    are older than its pre-roll; the same latched message twice (live and as the answer to the
    recorder's query) is written once; every file opened is reported (the launcher's list)."""
    cfg, clock, diag = _cfg(split_runs=True, preroll_s=0.3), Clock(), DiagCounters()
    opened: list[Path] = []
    rec = Recorder(cfg, tmp_path / "session.mcap", diag, wall=clock.wall, mono=clock.mono,
                   on_file=opened.append)
    epoch = pb.SimClock(seq=1, recv_time_ns=T0_NS, epoch_ns=T0_NS)
    idle = pb.TestState(seq=7, recv_time_ns=T0_NS + 100_000_000, reachable=True)
    _feed(rec, clock, [("cell1/sim/epoch", epoch, T0_NS),
                       ("cell1/test/state", idle, T0_NS + 100_000_000)])
    assert rec.missing_latched() == []
    rec.on_message("cell1/sim/epoch", epoch.SerializeToString())  # the query's answer, again
    assert diag.duplicates == 1
    _feed(rec, clock, synthetic_messages(1.0))
    rec.close()
    run_file = tmp_path / "cell1-20270115T080000Z.mcap"
    assert opened == [tmp_path / "session.mcap", run_file]
    run = _decoded(run_file)
    assert [(t, lt) for t, lt, _ in run[:2]] == [("cell1/sim/epoch", T0_NS),
                                                 ("cell1/test/state", T0_NS + 100_000_000)]
    assert [d.seq for t, _, d in run if t == "cell1/test/state"] == [7, 1, 2]  # each once
    assert len([1 for t, _, _ in run if t == "cell1/sim/epoch"]) == 1
    session = _decoded(tmp_path / "session.mcap")
    assert len([1 for t, _, _ in session if t == "cell1/sim/epoch"]) == 1


def test_a_continuation_file_starts_with_the_latched_state(tmp_path: Path) -> None:
    """The disk is full when the test state arrives; the retry's ``<stem>.1.mcap`` still starts
    with it, at its original time."""
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full")
    out = tmp_path / "run.mcap"
    out.symlink_to("/dev/full")  # every write: ENOSPC
    clock, diag = Clock(), DiagCounters()
    rec = Recorder(_cfg(), out, diag, wall=clock.wall, mono=clock.mono)
    state = pb.TestState(seq=3, recv_time_ns=T0_NS, running=True, run_id="r")
    _feed(rec, clock, [("cell1/test/state", state, T0_NS)])
    assert diag.state == "error" and rec.unwritten() == 1
    clock.t += 1.0  # the retry, in a new file
    pose_t = T0_NS + 2 * 10**9
    _feed(rec, clock, [("cell1/robot/pose", pb.Pose(seq=1, recv_time_ns=pose_t), pose_t)])
    rec.close()
    got = _decoded(tmp_path / "run.1.mcap")
    assert [(t, lt) for t, lt, _ in got] == [("cell1/test/state", T0_NS),
                                             ("cell1/robot/pose", pose_t)]
