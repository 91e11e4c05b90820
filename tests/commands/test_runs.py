"""The test engineer's commands, run as processes: ``catalog add``, ``runs`` (list, ``--json``
against ``loadcomp report --json``), ``runs show``, ``runs export``, ``runs report --html``,
``catalog rebuild``; and the pure parts (dates)."""

from __future__ import annotations

import csv
import json
import shutil
import subprocess
from datetime import datetime, timedelta, timezone
from html.parser import HTMLParser
from pathlib import Path

import pytest

from loadcomp.commands.runs import parse_when, procedure_text, recordings_in
from tests.catalog.conftest import simulated
from tests.helpers import loadcomp


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("runs_cli")
    return {"ta22": simulated(d / "ta22.mcap", seed=11),
            "tight": simulated(d / "tight.mcap", seed=12, peaks={"tolerance_kgf": 0.001}),
            "steps": simulated(d / "steps.mcap", seed=13, procedure=[
                {"depth_mm": 50, "rate_cpm": 100, "count": 34},
                {"depth_mm": 60, "rate_cpm": 120, "count": 34}])}


@pytest.fixture(scope="module")
def catalog(files: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> str:
    path = tmp_path_factory.mktemp("runs_cat") / "catalog.sqlite"
    proc = loadcomp("catalog", "add", "--catalog", str(path), *map(str, files.values()))
    assert proc.stderr.count("added:") == 3, proc.stderr
    again = loadcomp("catalog", "add", "--catalog", str(path), str(files["ta22"]))
    assert "known:" in again.stderr and "added:" not in again.stderr
    return str(path)


def _runs(catalog: str, *args: str) -> list[dict[str, object]]:
    return json.loads(loadcomp("runs", "--catalog", catalog, "--json", *args).stdout)


def test_runs_json_gives_what_report_json_gives(files: dict[str, Path], catalog: str) -> None:
    rows = {Path(str(r["recording"]["path"])).name: r  # type: ignore[index]
            for r in _runs(catalog)}
    assert set(rows) == {"ta22.mcap", "tight.mcap", "steps.mcap"}
    for name in ("ta22", "steps"):
        rep = json.loads(loadcomp("report", str(files[name]), "--json").stdout)
        rep.pop("source")
        assert rows[f"{name}.mcap"]["report"] == rep, name
    assert rows["tight.mcap"]["passed"] is False and rows["ta22.mcap"]["passed"] is True


def test_runs_filters_and_table(catalog: str) -> None:
    assert [r["recording"]["name"] for r in _runs(catalog, "--failed")] == ["tight.mcap"]
    assert len(_runs(catalog, "--object", "TA22", "--cell", "cell1", "--since", "2025-06-01")) == 3
    assert _runs(catalog, "--since", "7d") == []  # the simulated sessions are of 2026-01-01
    table = loadcomp("runs", "--catalog", catalog).stdout
    assert "3 run(s)" in table and "50 mm · 100 cpm · 36×" in table and "FAIL" in table
    bad = loadcomp("runs", "--catalog", catalog, "--since", "last tuesday", check=False)
    assert bad.returncode == 2 and "not a date" in bad.stderr


def test_runs_show(catalog: str) -> None:
    rid = next(r["id"] for r in _runs(catalog) if r["recording"]["name"] == "steps.mcap")
    d = json.loads(loadcomp("runs", "show", f"#{rid}", "--catalog", catalog, "--json").stdout)
    assert [s["step"] for s in d["procedure"]] == [0, 1]
    assert {r["stream"] for r in d["procedure"][1]["results"]} == {"uncompensated", "diff"}
    assert d["calibration"]["provenance"].startswith("pipeline compensator")
    text = loadcomp("runs", "show", str(rid), "--catalog", catalog).stdout
    assert "step 1: 60 mm, 120 cpm, 34 compressions" in text and "whole run" in text
    assert d["recording"]["sha256"] in text.replace("\n", "")
    missing = loadcomp("runs", "show", "cell7-x", "--catalog", catalog, check=False)
    assert missing.returncode == 1 and "no run 'cell7-x'" in missing.stderr


def test_runs_export_csv_and_parquet(catalog: str, tmp_path: Path) -> None:
    import pyarrow.parquet as pq

    loadcomp("runs", "export", "--since", "2025-01-01", "--csv", str(tmp_path / "all.csv"),
             "--catalog", catalog)
    with open(tmp_path / "all.csv") as f:
        rows = list(csv.DictReader(f))
    with open(tmp_path / "all.summary.csv") as f:
        summary = list(csv.DictReader(f))
    runs = _runs(catalog)
    info = json.loads(loadcomp("catalog", "info", "--catalog", catalog).stdout)
    assert len(rows) == info["peaks"] and len({r["run"] for r in rows}) == 3
    assert len(summary) == info["results"]
    steps = next(r for r in runs if r["recording"]["name"] == "steps.mcap")
    pooled = [s for s in summary if s["run"] == str(steps["id"]) and s["step"] == ""
              and s["stream"] == "diff"]
    assert float(pooled[0]["mean_dev_kgf"]) == steps["report"]["estimators"]["diff"][
        "mean_dev_kgf"]
    one = next(r for r in rows if r["counted"] == "True")
    assert float(one["deviation_n"]) == pytest.approx(
        float(one["peak_force_n"]) - float(one["reference_force_n"]), abs=1e-9)

    loadcomp("runs", "export", f"#{steps['id']}", "--parquet",
             str(tmp_path / "one.parquet"), "--catalog", catalog)
    t = pq.read_table(tmp_path / "one.parquet")
    assert t.num_rows == sum(1 for r in rows if r["run"] == str(steps["id"]))
    assert t.schema.field("peak_force_n").type == "double"
    assert pq.read_table(tmp_path / "one.summary.parquet").num_rows == 6  # 3 scopes × 2 streams
    both = loadcomp("runs", "export", "--csv", "a.csv", "--parquet", "b.pq", "--catalog",
                    catalog, check=False)
    assert both.returncode == 2


class _Refs(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.refs: list[str] = []
        self.tags: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.tags.append(tag)
        self.refs += [v or "" for k, v in attrs if k in ("src", "href", "xlink:href", "data")]


def test_runs_report_html_is_self_contained(catalog: str, files: dict[str, Path],
                                            tmp_path: Path) -> None:
    tight = next(r for r in _runs(catalog) if r["recording"]["name"] == "tight.mcap")
    out = tmp_path / "report.html"
    loadcomp("runs", "report", f"#{tight['id']}", "--html", str(out), "--catalog", catalog)
    text = out.read_text()
    p = _Refs()
    p.feed(text)
    assert p.tags.count("svg") == 2 and "link" not in p.tags and "script" not in p.tags
    assert all(r.startswith("#") for r in p.refs), [r for r in p.refs if not r.startswith("#")]
    assert "url(" not in text.split("</style>")[0]  # no fetched CSS resources
    for fact in (tight["run_id"], tight["recording"]["sha256"], "tight.mcap", "FAIL",
                 "pipeline compensator", "≤ 0.001 kgf", "settling"):
        assert fact in text, fact


@pytest.mark.skipif(shutil.which("chromium") is None, reason="headless Chromium not installed")
def test_runs_report_renders_in_headless_chromium(catalog: str, tmp_path: Path) -> None:
    out = tmp_path / "report.html"
    run = _runs(catalog)[0]
    loadcomp("runs", "report", str(run["id"]), "--html", str(out), "--catalog", catalog)
    png = tmp_path / "report.png"
    proc = subprocess.run(
        ["chromium", "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
         "--disable-background-networking", "--window-size=1100,2400",
         f"--screenshot={png}", out.as_uri()], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert png.stat().st_size > 50_000  # a rendered page with plots, not a blank one


def test_catalog_rebuild_of_a_folder(files: dict[str, Path], tmp_path: Path) -> None:
    d = tmp_path / "lab"
    (d / "week1").mkdir(parents=True)
    shutil.copy(files["ta22"], d / "week1" / "a.mcap")
    data = files["steps"].read_bytes()
    (d / "killed.mcap").write_bytes(data[: len(data) // 2])
    loadcomp("recover", str(d / "killed.mcap"))  # its recovered twin stays beside it
    assert (d / "killed.recovered.mcap").exists()
    assert [p.name for p in recordings_in(d)] == ["killed.mcap", "a.mcap"]
    cat = str(tmp_path / "rebuilt.sqlite")
    first = loadcomp("catalog", "rebuild", str(d), "--catalog", cat)
    assert "2 added, 0 already catalogued" in first.stderr and "damaged" in first.stderr
    (d / "week1" / "a.mcap").rename(d / "a-moved.mcap")
    again = loadcomp("catalog", "rebuild", str(d), "--catalog", cat)
    assert "0 added, 2 already catalogued (1 moved)" in again.stderr
    paths = {r["recording"]["path"] for r in _runs(cat)}
    assert str((d / "a-moved.mcap").resolve()) in paths


def test_reading_commands_leave_no_empty_catalog_behind(tmp_path: Path) -> None:
    where = tmp_path / "none.sqlite"
    proc = loadcomp("runs", "--catalog", str(where), check=False)
    assert proc.returncode == 1 and "no catalog at" in proc.stderr and not where.exists()


def test_parse_when() -> None:
    tz = timezone(timedelta(hours=1))
    now = datetime(2026, 12, 17, 15, 30, tzinfo=tz)  # a Thursday

    def at(*a: int) -> int:
        return int(datetime(*a, tzinfo=tz).timestamp() * 1e9)  # type: ignore[misc]

    assert parse_when("monday", now) == at(2026, 12, 14)
    assert parse_when("Thursday", now) == at(2026, 12, 17)
    assert parse_when("friday", now) == at(2026, 12, 11)
    assert parse_when("today", now) == at(2026, 12, 17)
    assert parse_when("yesterday", now) == at(2026, 12, 16)
    assert parse_when("36h", now) == at(2026, 12, 16, 3, 30)
    assert parse_when("7d", now) == at(2026, 12, 10, 15, 30)
    assert parse_when("2026-12-01", now) == at(2026, 12, 1)
    assert parse_when("2026-12-01T08:00:00+00:00", now) == at(2026, 12, 1, 9)
    with pytest.raises(ValueError, match="not a date"):
        parse_when("next week", now)


def test_procedure_text() -> None:
    assert procedure_text([{"depth_mm": 50.0, "rate_cpm": 100.0, "count": 60},
                           {"depth_mm": 62.5, "rate_cpm": 120.0, "count": 30}]) \
        == "50 mm · 100 cpm · 60×; 62.5 mm · 120 cpm · 30×"
    assert procedure_text([]) == "—"
