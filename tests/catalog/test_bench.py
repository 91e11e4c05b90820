"""``loadcomp bench catalog`` runs and measures what it says (figures, not timed assertions)."""

from __future__ import annotations

from pathlib import Path

from loadcomp.catalog.bench import bench_catalog


def test_bench_catalog_fills_and_queries(recordings: dict[str, Path]) -> None:
    r = bench_catalog(file=recordings["ta22"], runs=5, repeat=1)
    assert r["rows"]["runs"] == 5 and r["rows"]["peaks"] == 5 * 36
    assert r["rows"]["calibrations"] == 1 and r["backend"] == "sqlite"
    assert set(r["per_run"]) == {"open_s", "sha256_s", "read_s", "insert_s", "total_s"}
    assert all(v > 0 for v in r["per_run"].values()) and all(v > 0 for v in r["queries"].values())
    assert r["file_bytes"] == recordings["ta22"].stat().st_size
