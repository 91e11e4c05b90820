"""A run enters the catalog by itself: the pure run-end tracking, the file finding, and
``loadcomp run`` end to end (real processes on loopback), one file per session and one per run."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

from loadcomp.catalog import Catalog
from loadcomp.catalog.db import sqlite_url
from loadcomp.catalog.extract import software_version
from loadcomp.catalog.live import RunEnds, run_files, session_files
from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.recording.mcapio import RecordingWriter
from tests.helpers import loadcomp, start_run, wait_up, write_pipeline

SHORT_SIM = {"idle_before_s": 2.0, "idle_after_s": 1.0,
             "procedure": [{"depth_mm": 50, "rate_cpm": 120, "count": 10}]}


def test_run_ends() -> None:
    e = RunEnds()

    def st(running: bool, run_id: str, reachable: bool = True) -> str | None:
        return e.update(pb.TestState(running=running, run_id=run_id, reachable=reachable))

    assert st(False, "") is None
    assert st(True, "a") is None and st(True, "a") is None
    assert st(False, "a", reachable=False) is None  # controller away: the run goes on
    assert st(False, "a") == "a" and st(False, "a") is None
    assert st(True, "b") is None and st(True, "c") == "b"  # a new id ends the old run
    assert e.seen == ["a", "b", "c"]


_OPEN: list[RecordingWriter] = []  # writers still writing (a dropped writer finishes its file)


def _file(path: Path, role: str, run_id: str, *, finish: bool = True) -> Path:
    w = RecordingWriter(path)
    w.metadata("recording", {"role": role, "run_id": run_id})
    w.write("cell1/test/state", pb.TestState(recv_time_ns=1, run_id=run_id), 1)
    if finish:
        w.finish()
    else:
        w.checkpoint()
        _OPEN.append(w)
    return path


def test_run_and_session_files(tmp_path: Path) -> None:
    since = time.time_ns() - 1_000_000_000
    _file(tmp_path / "r1.mcap", "run", "r1")
    _file(tmp_path / "r1.1.mcap", "run", "r1")  # a continuation after a recorder restart
    _file(tmp_path / "r2.mcap", "run", "r2")
    _file(tmp_path / "r1x.mcap", "run", "r1", finish=False)  # still being written: not yet
    _file(tmp_path / "r1.recovered.mcap", "run", "r1")
    old = _file(tmp_path / "r1-old.mcap", "run", "r1")
    os.utime(old, ns=(since - 10**12, since - 10**12))
    _file(tmp_path / "sess.mcap", "session", "")
    assert [p.name for p in run_files(tmp_path, "r1", since)] == ["r1.1.mcap", "r1.mcap"]
    _file(tmp_path / "sess.3.mcap", "session", "")
    assert [p.name for p in session_files(tmp_path / "sess.mcap", since)] == [
        "sess.mcap", "sess.3.mcap"]


def _catalog(tmp: Path) -> Catalog:
    return Catalog.open(sqlite_url(tmp / "recordings" / "catalog.sqlite"), create=False)


def test_a_default_run_ends_with_its_run_in_the_catalog(tmp_path: Path) -> None:
    cfg = write_pipeline(tmp_path, sim=SHORT_SIM)
    out = tmp_path / "recordings" / "session.mcap"
    proc = start_run(cfg, out, 12)
    _, err = proc.communicate(timeout=180)
    assert proc.returncode == 0, err
    assert "catalog (sqlite:///" in err and "← session.mcap" in err, err
    with _catalog(tmp_path) as cat:
        (run,) = cat.runs()
        assert cat.detail(run["id"])["software_version"] == software_version()  # this one
    assert run["recording"]["path"] == str(out.resolve()) and run["ended"]
    assert run["origin"] == "live" and run["test_object"] == "TA22"
    assert run["procedure"][0]["count"] == 10 and run["procedure"][0]["rate_cpm"] == 120
    listed = json.loads(loadcomp("runs", "--json", "--config", str(cfg)).stdout)
    rep = json.loads(loadcomp("report", str(out), "--json").stdout)
    rep.pop("source")
    assert [r["report"] for r in listed] == [rep]
    assert rep["estimators"]["diff"]["n"] >= 5


def test_with_one_file_per_run_the_run_is_catalogued_when_it_ends(tmp_path: Path) -> None:
    cfg = write_pipeline(tmp_path, sim=SHORT_SIM, recorder={"split_runs": True})
    out = tmp_path / "recordings" / "session.mcap"
    proc = start_run(cfg, out, 15)
    _, err = proc.communicate(timeout=180)
    assert proc.returncode == 0, err
    with _catalog(tmp_path) as cat:
        (run,) = cat.runs()
        rec = cat.known(run["recording"]["sha256"])
        session = cat.known(cat.runs()[0]["recording"]["sha256"])
        counts = cat.counts()
    assert rec is not None and session is not None
    assert run["recording"]["role"] == "run" and run["recording"]["name"] != "session.mcap"
    assert counts["recordings"] == 2 and counts["runs"] == 1  # the session file: no run in it
    # added while the session went on: before the recorder finished the session file
    assert rec.added_ns < out.stat().st_mtime_ns - 1_000_000_000, err


def test_a_killed_recorder_leaves_a_damaged_file_catalogued_with_what_recover_said(
        tmp_path: Path) -> None:
    import signal

    import psutil

    cfg = write_pipeline(tmp_path, sim=SHORT_SIM)
    out = tmp_path / "recordings" / "session.mcap"
    proc = start_run(cfg, out, 14)
    try:
        wait_up(proc)
        time.sleep(4.0)  # into the run
        (rec,) = [c for c in psutil.Process(proc.pid).children(recursive=True)
                  if "services.recorder" in " ".join(c.cmdline())]
        os.kill(rec.pid, signal.SIGKILL)  # the launcher restarts it: session.1.mcap
        _, err = proc.communicate(timeout=180)
    finally:
        proc.kill()
    assert proc.returncode == 0, err
    assert "← session.mcap (damaged: read through recover)" in err, err
    assert "← session.1.mcap" in err, err
    with _catalog(tmp_path) as cat:
        runs = {r["recording"]["name"]: r for r in cat.runs()}
        killed = cat.detail(runs["session.mcap"]["id"])
    assert killed["recording"]["damaged"] and not runs["session.1.mcap"]["recording"]["damaged"]
    lines = killed["recording"]["recover"]["lines"]
    assert any(line.startswith("lost:") for line in lines), lines
    assert not killed["ended"]  # the run's end went to the continuation
