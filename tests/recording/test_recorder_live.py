"""The recorder as a real process: per-run files from a `loadcomp run`, read back by a reader nobody
here wrote; kill -9 mid-run, recover, count against the other services' diag counters; unwritable
folder and full disk reported on diag while the recorder keeps running."""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from foxglove_schemas_protobuf.Log_pb2 import Log as FoxgloveLog
from google.protobuf import descriptor_pb2
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.recording.mcapio import file_info
from loadcomp.runtime.bus import Publisher
from tests.live_runs import KilledRun, LiveRun
from tests.recording.conftest import T0_NS
from tests.services.cellproc import Cell


def third_party_decode(path: Path) -> list[tuple[str, str, int, int, Any]]:
    """(topic, schema name, log_time, sequence, decoded) via mcap-protobuf-support's
    DecoderFactory, which knows nothing of loadcomp: only the schemas embedded in the file."""
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [(c.topic, s.name if s else "", m.log_time, m.sequence, d)
                for s, c, m, d in reader.iter_decoded_messages(log_time_order=False)]


@pytest.fixture(scope="module")
def split_dir(split_run: LiveRun) -> Path:
    """The folder of the suite's one-file-per-run run (estimation off)."""
    assert split_run.returncode == 0, split_run.err
    return split_run.out.parent


def test_one_file_per_run_plus_the_idle_session_file(split_dir: Path) -> None:
    files = sorted(p.name for p in split_dir.glob("*.mcap"))
    assert len(files) == 2 and "session.mcap" in files, files
    run_file = split_dir / next(f for f in files if f != "session.mcap")
    run = third_party_decode(run_file)
    states = [(t, d) for topic, _, t, _, d in run if topic == "cell1/test/state"]
    (t_before, before), (rise, first), *_ = states
    # latched: the file opens with the state before the run (at its own time), then the rise
    assert not before.running and first.running and not states[-1][1].running
    assert t_before < rise and before.seq < first.seq
    assert run_file.name == f"{first.run_id}.mcap"  # named from TestState.run_id (UTC start)
    poses = [(t, d) for topic, _, t, _, d in run if topic == "cell1/robot/pose"]
    assert poses[0][0] < rise - 1_500_000_000  # the pre-roll holds the tare window
    seqs = [d.seq for _, d in poses]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs))), "no pose lost inside the run"
    wrenches = [d for topic, _, _, _, d in run if topic == "cell1/ft/wrench"]
    assert max(w.force_n for w in wrenches) > 500  # 50 mm into TA22: the compressions are in it
    session = third_party_decode(split_dir / "session.mcap")
    s_poses = [t for topic, _, t, _, _ in session if topic == "cell1/robot/pose"]
    # outside the run only — except the few poses that reached the recorder before the run's start
    # state did (the file is switched on the state's arrival; poses are received at once, the state
    # through an RWS poll): at most one poll period and the hop, < 100 ms here
    assert s_poses and all(t < rise + 100_000_000 or t > poses[-1][0] for t in s_poses)


def test_files_are_chunked_compressed_indexed_and_fully_decodable(split_dir: Path) -> None:
    for path in split_dir.glob("*.mcap"):
        info = file_info(path)  # needs the summary: the file was finished on SIGTERM
        assert info.chunks >= 3 and set(info.compression) == {"zstd"}, (path, info.compression)
        assert {"pipeline", "recording"} <= set(info.metadata)
        decoded = third_party_decode(path)
        assert len(decoded) == info.messages  # every message decoded, none skipped
        for c in info.channels:
            assert c.encoding == "protobuf" and c.schema.startswith(("loadcomp.", "foxglove."))
        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
        assert summary is not None
        for schema in summary.schemas.values():
            fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
            names = {fd.name for fd in fds.file}
            for fd in fds.file:  # complete: every import is in the set
                assert set(fd.dependency) <= names, (schema.name, fd.dependency)


def test_service_logs_are_recorded_as_foxglove_log(split_dir: Path) -> None:
    session = third_party_decode(split_dir / "session.mcap")
    logs = [(topic, schema, t, d) for topic, schema, t, _, d in session
            if topic.startswith("cell1/log/")]
    services = {topic.rsplit("/", 1)[1] for topic, _, _, _ in logs}
    assert {"recorder", "egm_ingest", "netft_ingest", "rws_supervisor"} <= services, services
    assert all(schema == "foxglove.Log" for _, schema, _, _ in logs)
    for topic, _, t, d in logs:
        assert d.name == topic.rsplit("/", 1)[1] and d.level >= FoxgloveLog.INFO
        assert t == d.timestamp.seconds * 1_000_000_000 + d.timestamp.nanos  # log_time
    texts = [d.message for _, _, _, d in logs]
    assert any("recording" in m and "session.mcap" in m for m in texts)
    assert not any("robotics" in m for m in texts)  # the RWS password never reaches the bus


def test_kill_9_then_recover_and_count_against_diag(recorder_killed_run: KilledRun) -> None:
    run = recorder_killed_run
    out, err, report = run.out, run.err, run.recovered
    assert run.returncode in (0, 1), err  # the launcher reports the crash of the killed child
    assert out.stat().st_size >= run.size_at_kill  # the restarted recorder did not overwrite it
    with pytest.raises(Exception):  # noqa: B017 - unfinished: no summary, readers refuse it
        file_info(out)

    assert report.messages > 1000 and report.anything_lost and not report.complete
    got = third_party_decode(report.output)
    # the last egm_ingest diag that made it into the file: every pose it counts is before it
    order = [(topic, d) for topic, _, _, _, d in got]
    i_diag = max(i for i, (topic, _) in enumerate(order) if topic == "cell1/diag/egm_ingest")
    published = order[i_diag][1].published
    poses_before = [d for topic, d in order[:i_diag] if topic == "cell1/robot/pose"]
    assert len(poses_before) == published, "every pose egm_ingest had published was recorded"
    seqs = [d.seq for topic, d in order if topic == "cell1/robot/pose"]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))
    # the restarted recorder went on in the continuation (finished on SIGTERM)
    cont = run.continuation
    later = third_party_decode(cont)
    assert file_info(cont).messages == len(later)
    later_poses = [(t, d.seq) for topic, _, t, _, d in later if topic == "cell1/robot/pose"]
    later_seqs = [q for _, q in later_poses]
    final = [d for topic, _, _, _, d in later if topic == "cell1/diag/egm_ingest"][-1]
    # the new subscription reaches the router while poses flow: Zenoh may deliver the first one
    # and not the few published while the route settles (seen once on a loaded machine: 3
    # poses); from 0.1 s after its first pose on, the restarted recorder misses none
    settled = [q for t, q in later_poses if t >= later_poses[0][0] + 100_000_000]
    assert settled == list(range(settled[0], settled[0] + len(settled)))
    assert len(later_seqs) >= later_seqs[-1] - later_seqs[0] + 1 - 25
    gap = later_seqs[0] - seqs[-1] - 1  # unflushed at the kill + while the recorder was down
    assert gap > 0 and final.published >= len(seqs) + gap + len(later_seqs)
    lost = final.published - len(seqs) - len(later_seqs)
    print(f"kill -9: kept {len(seqs)} poses, {lost} lost while the recorder was down or "
          f"unflushed, {len(later_seqs)} after the restart; report: {report.lines()[-1]}")


def _pose(i: int) -> pb.Pose:
    t = T0_NS + i * 4_000_000
    return pb.Pose(seq=i, recv_time_ns=t, source_time_ns=t, z_mm=float(i))


def _until(pred: Callable[[], bool], timeout: float, step: Callable[[], None]) -> None:
    deadline = time.monotonic() + timeout
    while not pred():
        assert time.monotonic() < deadline, "condition not reached"
        step()
        time.sleep(0.05)


def test_unwritable_folder_and_full_disk_are_diag_errors(
    cell_factory: Callable[..., Cell],
) -> None:
    cell = cell_factory(recorder={"retry_s": 0.5, "flush_s": 0.2})
    pub = Publisher(cell.session, cell.key("robot/pose"), "loadcomp.Pose")
    n = 0

    def publish(k: int = 20) -> None:
        nonlocal n
        for _ in range(k):
            n += 1
            pub.put(_pose(n))

    # 1. the output folder cannot be created: error on diag, drops counted, recorder alive
    blocker = cell.tmp / "blocker"
    blocker.write_text("a file where the folder should be")
    w = cell.watch("diag/recorder")
    cell.start("recorder", "--output", str(blocker / "sub" / "out.mcap"))
    key = cell.key("diag", "recorder")
    _until(lambda: (d := w.last(key)) is not None and d.received >= 200, 20, publish)
    d = w.last(key)
    assert d.state == "error" and "Not a directory" in d.last_error and str(blocker) in d.last_error
    assert d.dropped >= 200 and d.extra["unwritten"] >= 200
    assert cell.procs["recorder"].poll() is None
    blocker.unlink()  # fixed: the next retry records
    _until(lambda: w.last(key).state == "ok", 20, publish)
    assert cell.stop("recorder") == 0
    rec = third_party_decode(blocker / "sub" / "out.mcap")
    diags = [d for topic, _, _, _, d in rec if topic == key]
    assert any("Not a directory" in x.last_error and x.extra["unwritten"] >= 200 for x in diags)
    assert [topic for topic, *_ in rec].count(cell.key("robot/pose")) > 0

    # 2. a full disk (the output is /dev/full): ENOSPC on diag; the retry goes to a new file
    if not os.path.exists("/dev/full"):
        return
    full = cell.tmp / "full.mcap"
    full.symlink_to("/dev/full")
    w2 = cell.watch("diag/recorder")
    cell.start("recorder", "--output", str(full))
    # the error is on diag (last_error, write_errors); its state may already be "ok" again in the
    # first diag that reaches this session (the retry file can open before the peers are linked)
    _until(lambda: any("No space left" in x.last_error and x.extra.get("write_errors", 0) >= 1
                       for x in w2.msgs(key)), 20, publish)
    assert cell.procs["recorder"].poll() is None
    _until(lambda: (cell.tmp / "full.1.mcap").exists() and w2.last(key).state == "ok", 20, publish)
    assert cell.stop("recorder") == 0
    rec = third_party_decode(cell.tmp / "full.1.mcap")
    assert any("No space left" in x.last_error for topic, _, _, _, x in rec if topic == key)
