"""The catalog on real databases (each test on SQLite and on PostgreSQL): idempotent adds, the
report's figures, filters, damaged and unreadable files, two writers at once."""

from __future__ import annotations

import shutil
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from sqlalchemy.engine import make_url

from loadcomp.analysis.report import report_file
from loadcomp.catalog import AddResult, Catalog, CatalogError, RunFilter
from loadcomp.catalog.extract import read_recording
from loadcomp.recording.recover import recover
from tests.helpers import ROOT


def _open(url: str) -> Catalog:
    return Catalog.open(make_url(url))


def _report(path: Path) -> dict[str, object]:
    d = report_file(path).to_dict()
    d.pop("source")
    return d


def test_add_twice_changes_nothing(any_url: str, recordings: dict[str, Path]) -> None:
    with _open(any_url) as cat:
        first = cat.add_file(recordings["ta22"])
        before = cat.counts()
        again = cat.add_file(recordings["ta22"])
        assert first.added and not again.added
        assert again.recording_id == first.recording_id and again.runs == first.runs
        assert cat.counts() == before
        assert before["runs"] == 1 and before["peaks"] == 36 and before["calibrations"] == 1
        d = cat.detail(cat.runs()[0]["id"])  # added later, by hand: what made it is unknown
        assert d["software_version"] == "unknown" and d["recording"]["added_by"]


def test_the_catalog_gives_the_reports_figures(any_url: str, recordings: dict[str, Path]
                                               ) -> None:
    with _open(any_url) as cat:
        for name in ("ta22", "free", "two_steps"):
            cat.add_file(recordings[name])
        rows = {Path(r["recording"]["path"]).name: r for r in cat.runs()}
    for name in ("ta22", "free", "two_steps"):
        assert rows[f"{name}.mcap"]["report"] == _report(recordings[name]), name
    assert rows["free.mcap"]["report"]["estimators"]["diff"]["free_air"] is True


def test_filters(any_url: str, recordings: dict[str, Path]) -> None:
    with _open(any_url) as cat:
        for p in recordings.values():
            cat.add_file(p)
        names = {r["recording"]["name"] for r in cat.runs()}
        assert names == {f"{k}.mcap" for k in recordings}

        def pick(**kw: object) -> set[str]:
            return {r["recording"]["name"] for r in cat.runs(RunFilter(**kw))}  # type: ignore[arg-type]

        assert pick(cell="cellB") == {"cellB.mcap"}
        assert pick(test_object="ta22") == {"ta22.mcap", "two_steps.mcap", "failing.mcap"}
        assert pick(failed=True) == {"failing.mcap"}
        assert pick(rate_cpm=120) == {"two_steps.mcap"}  # its second step
        assert pick(rate_cpm=100, depth_mm=60) == {"two_steps.mcap"}
        assert len(pick(rate_cpm=100.2)) == len(recordings)
        assert pick(test_object="TA22", rate_cpm=100, failed=True) == {"failing.mcap"}
        starts = sorted((r["start_ns"], r["recording"]["name"]) for r in cat.runs())
        assert pick(since_ns=starts[-1][0]) == {starts[-1][1]}
        assert pick(since_ns=starts[-1][0] + 1) == set()
        assert len(pick(since_ns=starts[0][0])) == len(recordings)
        assert pick(since_ns=starts[0][0], until_ns=starts[0][0] + 1) == {starts[0][1]}


def test_runs_found_by_id_prefix_and_catalog_id(any_url: str, recordings: dict[str, Path]
                                                ) -> None:
    with _open(any_url) as cat:
        cat.add_file(recordings["ta22"])
        cat.add_file(recordings["two_steps"])
        cat.add_file(recordings["cellB"])
        runs = cat.runs()
        b = next(r for r in runs if r["cell"] == "cellB")
        assert cat.find("cellB") == b["id"] == cat.find(b["run_id"])
        assert cat.find(f"#{runs[0]['id']}") == runs[0]["id"]
        with pytest.raises(CatalogError, match="2 runs match 'cell1'"):
            cat.find("cell1")  # a prefix of both cell1 runs
        with pytest.raises(CatalogError, match="no run"):
            cat.find("cell9")


def test_a_damaged_recording_is_catalogued_with_what_recover_said(
        any_url: str, recordings: dict[str, Path], tmp_path: Path) -> None:
    src = recordings["ta22"]
    cut = tmp_path / "killed.mcap"
    data = src.read_bytes()
    cut.write_bytes(data[: int(len(data) * 0.8)])  # what a power loss leaves: no summary, a cut
    with _open(any_url) as cat:
        res = cat.add_file(cut)
        assert res.added and res.damaged and res.runs
        d = cat.detail(cat.runs()[0]["id"])
    rec = d["recording"]
    assert rec["damaged"] and rec["name"] == "killed.mcap"
    assert rec["recover"]["anything_lost"] and rec["recover"]["lost_bytes"] > 0
    assert any(line.startswith("lost:") and "nothing (" not in line[:14]
               for line in rec["recover"]["lines"])
    # the figures are those `loadcomp report` gives for the recovered file (here its peak
    # channel was in the lost tail: both compute the peaks from the forces that survived)
    recovered = recover(cut, tmp_path / "r.mcap")
    assert recovered.anything_lost and d["compressions"] > 0
    mine = {k: v for k, v in d["report"].items()}
    assert mine == _report(tmp_path / "r.mcap")


def test_an_unreadable_file_is_recorded_and_says_why(any_url: str, tmp_path: Path) -> None:
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    with _open(any_url) as cat:
        res = cat.add_file(empty)
        assert res.added and res.damaged and res.runs == []
        assert any("empty file" in n for n in res.notes)
        assert not cat.add_file(empty).added
        assert cat.counts()["recordings"] == 1 and cat.counts()["runs"] == 0


def test_two_threads_adding_the_same_recording_at_once(any_url: str,
                                                       recordings: dict[str, Path]) -> None:
    entry = read_recording(recordings["ta22"])
    cats = [_open(any_url), _open(any_url)]
    gate = threading.Barrier(2)
    out: list[AddResult] = []

    def add(cat: Catalog) -> None:
        gate.wait()
        out.append(cat.add(entry))

    threads = [threading.Thread(target=add, args=(c,)) for c in cats]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    added = sorted(bool(r.added) for r in out)
    assert added == [False, True]
    assert cats[0].counts()["runs"] == 1 and cats[0].counts()["peaks"] == 36
    for c in cats:
        c.close()


def test_two_cells_writing_at_once(any_url: str, recordings: dict[str, Path],
                                   tmp_path: Path) -> None:
    """Two processes (two cells' desks) add to one new catalog at the same moment: their own
    recording and a shared one. Each recording ends up once; the calibration they share once."""
    shared = tmp_path / "shared.mcap"
    shutil.copy(recordings["two_steps"], shared)
    procs = [subprocess.Popen(
        [sys.executable, "-m", "loadcomp.commands.cli", "catalog", "add", "--catalog", any_url,
         str(shared), str(recordings[own])], cwd=ROOT, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True) for own in ("ta22", "cellB")]
    outs = [p.communicate(timeout=120) for p in procs]
    for p, (_o, e) in zip(procs, outs, strict=True):
        assert p.returncode == 0, e
    assert sum(e.count("added:") for _o, e in outs) == 3, outs  # shared: once "added", once "known"
    with _open(any_url) as cat:
        counts = cat.counts()
        cells = sorted(r["cell"] for r in cat.runs())
    assert counts["recordings"] == 3 and counts["runs"] == 3 and counts["calibrations"] == 1
    assert cells == ["cell1", "cell1", "cellB"]
