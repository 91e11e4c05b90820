"""Recordings written with foxglove-sdk's writer and read through their indexes: files any reader
decodes, the same data back in the same order as ``mcap``'s own reader, valid by a third party's
checker (pymcap-cli doctor, in a throwaway venv)."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader

from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.recording.mcapio import RecordingWriter, file_info
from loadcomp.recording.stored import Recorded, iter_recorded, payloads_by_topic, read_metadata
from tests.mcap_check import decode_with_embedded_schemas
from tests.recording.conftest import write_synthetic

DOCTOR_VENV = Path("/tmp/loadcomp-test-doctor-venv")


def _write(path: Path, *, chunk_size: int = 4096, finish: bool = True) -> list[tuple[str, int]]:
    """Poses and wrenches, written out of log order in places (as a live recorder does)."""
    w = RecordingWriter(path, chunk_size=chunk_size)
    w.metadata("pipeline", {"a": "b"})
    sent: list[tuple[str, int]] = []
    t0 = 10**18
    for k in range(2000):
        t = t0 + k * 1_000_000
        w.write("cell1/ft/wrench", pb.Wrench(seq=k + 1, recv_time_ns=t, force_n=k * 0.1), t)
        sent.append(("cell1/ft/wrench", t))
        if k % 4 == 3:  # a pose received 3 ms earlier, written now
            tp = t - 3_000_000
            w.write("cell1/robot/pose", pb.Pose(seq=k // 4 + 1, recv_time_ns=tp, z_mm=k), tp)
            sent.append(("cell1/robot/pose", tp))
    if finish:
        w.finish()
    else:
        w.checkpoint(fsync=False)
    return sent


def _mcap_order(path: Path, topics: list[str] | None = None) -> list[tuple[str, int, bytes]]:
    with open(path, "rb") as f:
        return [(c.topic, m.log_time, m.data)
                for _s, c, m in make_reader(f).iter_messages(topics=topics)]


def test_a_written_file_reads_back_in_log_order_like_mcaps_own_reader(tmp_path: Path) -> None:
    path = tmp_path / "x.mcap"
    sent = _write(path)
    dec = decode_with_embedded_schemas(path)
    assert [m.seq for _, _, m in dec["cell1/robot/pose"]] == list(range(1, 501))
    # MCAP times: publish_time = log_time = the message's receive time
    assert all(lt == pt == m.recv_time_ns for v in dec.values() for lt, pt, m in v)
    ours = [(r.topic, r.log_time, r.data) for r in iter_recorded(path)]
    assert len(ours) == len(sent) == 2500
    assert ours == _mcap_order(path)
    assert [t for _, t, _ in ours] == sorted(t for _, t in sent)
    only = [(r.topic, r.log_time, r.data) for r in iter_recorded(path, ["cell1/robot/pose"])]
    assert only == _mcap_order(path, ["cell1/robot/pose"])
    assert len(payloads_by_topic(path)["cell1/ft/wrench"]) == 2000
    info = file_info(path)
    assert info.messages == 2500 and "pipeline" in info.metadata
    assert read_metadata(path) == {"pipeline": {"a": "b"}}


def test_an_unfinished_file_is_read_without_its_indexes(tmp_path: Path) -> None:
    path = tmp_path / "cut.mcap"
    sent = _write(path, finish=False)
    ours = list(iter_recorded(path))
    assert len(ours) == len(sent)
    assert read_metadata(path) == {"pipeline": {"a": "b"}}


class _FillsUp(io.BytesIO):
    """A file that holds 20 000 bytes, then fails a write with ENOSPC (partway through)."""

    def write(self, b: bytes) -> int:  # type: ignore[override]
        room = 20_000 - self.tell()
        if len(b) > room:
            super().write(bytes(b)[:max(room, 0)])
            raise OSError(28, "No space left on device")
        return super().write(b)


def test_a_write_error_is_raised_as_the_os_error(tmp_path: Path) -> None:
    w = RecordingWriter(_FillsUp(), chunk_size=4096)  # type: ignore[arg-type]
    with pytest.raises(OSError) as err:
        for k in range(10_000):
            w.write("cell1/ft/wrench", pb.Wrench(seq=k, recv_time_ns=k, force_n=1.0), k)
            if k % 100 == 0:
                w.checkpoint(fsync=False)
    assert err.value.errno == 28
    w.abandon()
    if Path("/dev/full").exists():  # every write fails: at the first checkpoint at the latest
        with pytest.raises(OSError) as full:
            RecordingWriter("/dev/full").checkpoint(fsync=False)
        assert full.value.errno == 28


@pytest.fixture(scope="session")
def doctor() -> Path:
    """pymcap-cli in a throwaway venv (not a dependency of the project)."""
    exe = DOCTOR_VENV / "bin" / "pymcap-cli"
    if not exe.exists():
        subprocess.run([sys.executable, "-m", "venv", str(DOCTOR_VENV)], check=True)
        subprocess.run([str(DOCTOR_VENV / "bin" / "pip"), "install", "-q", "pymcap-cli"],
                       check=True, timeout=600)
    return exe


def doctor_summaries(doctor: Path, paths: list[Path]) -> list[dict[str, object]]:
    """pymcap-cli doctor's summary and first problems of each file (run side by side)."""
    procs = [subprocess.Popen([str(doctor), "doctor", str(p), "--format", "jsonl"],
                              stdout=subprocess.PIPE, text=True) for p in paths]
    out = []
    for proc in procs:
        text, _ = proc.communicate(timeout=600)
        lines = [json.loads(x) for x in text.splitlines() if x.strip()]
        problems = [x for x in lines if x.get("type") == "finding"
                    and x.get("severity") in ("error", "warning")]
        summary = next(x for x in lines if x.get("type") == "summary")
        out.append({"summary": summary, "problems": problems[:5]})
    return out


@pytest.mark.slow
def test_recordings_pass_a_third_party_mcap_doctor(doctor: Path, tmp_path: Path) -> None:
    from tests.helpers import loadcomp, write_pipeline

    sim, rep, rec = tmp_path / "sim.mcap", tmp_path / "rep.mcap", tmp_path / "rec.mcap"
    # a short session (the checker takes ≈ 0.3 ms a message), with every kind of record in it
    cfg = write_pipeline(tmp_path, sim={"idle_before_s": 1.5, "idle_after_s": 0.5})
    loadcomp("simulate", "--case", "TA22-50mm-120cpm-2x", "--config", str(cfg), "--out", str(sim),
             "-e", "diff")
    loadcomp("replay", str(sim), "--out", str(rep), "-e", "ldd")
    cut = tmp_path / "cut.mcap"
    _write(cut, finish=False)
    loadcomp("recover", str(cut), "--out", str(rec))
    paths = [sim, rep, rec]
    for path, d in zip(paths, doctor_summaries(doctor, paths), strict=True):
        s = d["summary"]
        assert isinstance(s, dict)
        assert s["complete"] and s["chunks"] >= 1 and s["messages"] >= 2000, (path.name, s)
        assert s["errors"] == 0 and s["warnings"] == 0, (path.name, d["problems"])


def test_reading_in_a_second_process_gives_the_same_batches_and_messages(
        tmp_path: Path) -> None:
    from loadcomp.recording.stored import iter_columns, iter_columns_prefetched

    path = tmp_path / "s.mcap"
    write_synthetic(path, 3.0, checkpoint_every=500)  # several chunks
    topics = ["cell1/robot/pose", "cell1/ft/wrench"]
    for sel in (None, topics):
        want = list(iter_recorded(path, sel))
        assert len(want) > 1000
        batches = list(iter_columns_prefetched(path, sel))
        assert batches == list(iter_columns(path, sel))
        assert [Recorded(names[i], t, d) for names, ids, times, data in batches
                for i, t, d in zip(ids, times, data, strict=True)] == want
    with pytest.raises(FileNotFoundError):  # the reading process's error, raised here
        list(iter_columns_prefetched(tmp_path / "missing.mcap"))


def test_node_inputs_decoded_batch_by_batch_are_one_window_of_the_whole_file(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from dataclasses import fields

    import numpy as np

    from loadcomp.recording import reading
    from loadcomp.recording.stored import raw_columns, topics_of
    from loadcomp.runtime.topics import relative

    path = tmp_path / "s.mcap"
    write_synthetic(path, 6.0, checkpoint_every=700)  # ≈ 7 600 messages: two batches
    whole = reading.input_window(raw_columns(list(iter_recorded(
        path, [t for t in topics_of(path) if relative(t) in reading.NODE_INPUTS]))))
    assert whole.pose is not None and whole.wrench is not None and len(whole.wrench) == 6000
    for prefetch_from in (1 << 40, 0):  # in line, and from the reading process
        monkeypatch.setattr(reading, "PREFETCH_MIN_BYTES", prefetch_from)
        inp = reading.node_inputs(path)
        for got, want in ((inp.pose, whole.pose), (inp.wrench, whole.wrench)):
            for f in fields(want):
                assert np.array_equal(getattr(got, f.name), getattr(want, f.name)), f.name
        assert inp.states == whole.states and len(inp.states) == 2
        assert inp.reference is None and inp.accel is None and inp.boxes == []


def test_the_reading_process_imports_only_the_mcap_library_of_what_is_slow_to_import() -> None:
    """Its start-up is what a replay pays before the overlap pays back: a child that imported
    the numerics or the configuration (≈ 0.5 s) would make reading in a second process slower
    than reading in line, as it was with ``multiprocessing``."""
    import subprocess
    import sys

    code = ("import sys; import loadcomp.recording.stored; "
            "print(' '.join(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('loadcomp', 'numpy', 'scipy', 'pydantic', 'google', 'foxglove', 'zenoh'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["loadcomp", "loadcomp.recording", "loadcomp.recording.stored"]
