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
from tests.helpers import loadcomp
from tests.live_runs import KilledRun, LiveRun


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


def test_a_default_run_ends_with_its_run_in_the_catalog(default_run: LiveRun) -> None:
    run, out = default_run, default_run.out
    assert run.returncode == 0, run.err
    assert "catalog (sqlite:///" in run.err and f"← {out.name}" in run.err, run.err
    with _catalog(run.tmp) as cat:
        (entry,) = cat.runs()
        assert cat.detail(entry["id"])["software_version"] == software_version()  # this one
    assert entry["recording"]["path"] == str(out.resolve()) and entry["ended"]
    assert entry["origin"] == "live" and entry["test_object"] == "TA22"
    assert entry["procedure"][0]["count"] == 10 and entry["procedure"][0]["rate_cpm"] == 120
    listed = json.loads(loadcomp("runs", "--json", "--config", str(run.cfg)).stdout)
    rep = json.loads(loadcomp("report", str(out), "--json").stdout)
    rep.pop("source")
    assert [r["report"] for r in listed] == [rep]
    assert rep["estimators"]["diff"]["n"] >= 5


def test_with_one_file_per_run_the_run_is_catalogued_when_it_ends(split_run: LiveRun) -> None:
    run, out = split_run, split_run.out
    assert run.returncode == 0, run.err
    with _catalog(run.tmp) as cat:
        (entry,) = cat.runs()
        rec = cat.known(entry["recording"]["sha256"])
        counts = cat.counts()
    assert rec is not None
    assert entry["recording"]["role"] == "run" and entry["recording"]["name"] != out.name
    assert counts["recordings"] == 2 and counts["runs"] == 1  # the session file: no run in it
    # added while the session went on: before the recorder finished the session file
    assert rec.added_ns < out.stat().st_mtime_ns - 1_000_000_000, run.err


def test_a_killed_recorder_leaves_a_damaged_file_catalogued_with_what_recover_said(
        recorder_killed_run: KilledRun) -> None:
    run = recorder_killed_run
    assert run.returncode == 0, run.err
    assert f"← {run.out.name} (damaged: read through recover)" in run.err, run.err
    assert f"← {run.continuation.name}" in run.err, run.err
    with _catalog(run.tmp) as cat:
        runs = {r["recording"]["name"]: r for r in cat.runs()}
        killed = cat.detail(runs[run.out.name]["id"])
    assert killed["recording"]["damaged"]
    assert not runs[run.continuation.name]["recording"]["damaged"]
    lines = killed["recording"]["recover"]["lines"]
    assert any(line.startswith("lost:") for line in lines), lines
    assert not killed["ended"]  # the run's end went to the continuation
