"""``loadcomp bench catalog``: what the catalog costs a run, and how it answers when it is full.

1. **Per run** (what ``loadcomp run`` adds at its end): a fresh catalog gets one recording
   (a simulated session of the default case, or ``--file``); timed apart: opening (schema
   check), sha256 of the file, reading it (runs, the report's figures, peaks), the insert.
2. **A full catalog**: the same entry inserted ``runs`` times as distinct recordings (another
   sha256, start times a day apart), then the queries a test engineer makes: every run, the
   failed ones, the last week, one run's detail and peaks, an export of ten runs.

Wall-clock seconds (``time.perf_counter``), medians of ``repeat`` trials.
"""

from __future__ import annotations

import dataclasses
import hashlib
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from sqlalchemy.engine import URL

DAY_NS = 86_400 * 10**9


def _median_s(fn: Callable[[], Any], repeat: int) -> float:
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return statistics.median(out)


def sample_recording(directory: Path) -> Path:
    """A simulated session of the repo pipeline's procedure (TA22, 60 compressions)."""
    from loadcomp.analysis.simulate import simulate
    from loadcomp.processing.settings import NodeSettings
    from loadcomp.runtime.config import default_pipeline_data, parse_config
    from loadcomp.sim import cell_params

    cfg = parse_config(default_pipeline_data())
    out = directory / "sample.mcap"
    simulate(cell_params(cfg), cfg, NodeSettings.from_config(cfg), output=out, case="sample")
    return out


def bench_catalog(*, file: Path | None = None, url: URL | None = None, runs: int = 500,
                  repeat: int = 3) -> dict[str, Any]:
    from loadcomp.catalog.db import sqlite_url
    from loadcomp.catalog.export import tables
    from loadcomp.catalog.extract import file_digest, read_recording
    from loadcomp.catalog.repository import Catalog, RunFilter

    with tempfile.TemporaryDirectory(prefix="loadcomp-bench-catalog-") as tmp:
        d = Path(tmp)
        path = file if file is not None else sample_recording(d)
        per: dict[str, list[float]] = {"open_s": [], "sha256_s": [], "read_s": [],
                                       "insert_s": []}
        for i in range(repeat):
            t0 = time.perf_counter()
            cat = Catalog.open(sqlite_url(d / f"one{i}.sqlite"))
            t1 = time.perf_counter()
            dg = file_digest(path)
            t2 = time.perf_counter()
            entry = read_recording(path, digest=dg)
            t3 = time.perf_counter()
            cat.add(entry)
            t4 = time.perf_counter()
            cat.close()
            for k, dt in zip(per, (t1 - t0, t2 - t1, t3 - t2, t4 - t3), strict=True):
                per[k].append(dt)
        one = {k: statistics.median(v) for k, v in per.items()}
        one["total_s"] = sum(one.values())

        full = Catalog.open(url if url is not None else sqlite_url(d / "full.sqlite"))
        if full.counts()["recordings"]:
            full.close()
            raise ValueError("the bench fills its catalog with copies: give an empty database")
        t = time.perf_counter()
        for i in range(runs):
            rec = dataclasses.replace(entry.recording, sha256=hashlib.sha256(
                f"{entry.recording.sha256}/{i}".encode()).hexdigest(), path=f"{path}#{i}")
            copies = [dataclasses.replace(r, start_ns=r.start_ns - (runs - i) * DAY_NS)
                      for r in entry.runs]
            full.add(dataclasses.replace(entry, recording=rec, runs=copies))
        fill_s = time.perf_counter() - t
        all_runs = full.runs()
        last = all_runs[-1]["id"]
        week = all_runs[-1]["start_ns"] - 7 * DAY_NS
        q = {
            "runs_all_s": _median_s(full.runs, repeat),
            "runs_failed_s": _median_s(lambda: full.runs(RunFilter(failed=True)), repeat),
            "runs_last_week_s": _median_s(lambda: full.runs(RunFilter(since_ns=week)), repeat),
            "show_one_s": _median_s(lambda: full.detail(full.find(f"#{last}")), repeat),
            "peaks_one_s": _median_s(lambda: full.peaks([last]), repeat),
            "export_ten_s": _median_s(lambda: tables(full, [r["id"] for r in all_runs[-10:]]),
                                      repeat),
        }
        counts = full.counts()
        backend = full.engine.url.get_backend_name()
        size = (d / "full.sqlite").stat().st_size if url is None else None
        full.close()
    return {"file": str(path) if file is not None else "simulated default session",
            "file_bytes": dg[1], "per_run": one, "backend": backend, "runs": runs,
            "fill_s": fill_s, "fill_per_run_ms": 1e3 * fill_s / max(runs, 1), "queries": q,
            "rows": counts, "sqlite_bytes": size}


__all__ = ["bench_catalog", "sample_recording"]
