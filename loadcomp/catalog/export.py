"""``loadcomp runs export``: the catalog's runs as tables a spreadsheet or a notebook reads.

Two tables: one row per compression and stream (``OUT``), and one row per run, step and stream
(``<OUT stem>.summary<suffix>``: the report's figures; ``step`` empty = the whole run). Forces in
N (compression positive), deviations in N and kgf (1 kgf = 9.80665 N), depths in mm, times as
integer ns since the Unix epoch (UTC) and as ISO 8601.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from loadcomp.catalog.repository import Catalog, iso
from loadcomp.processing.peaks import KGF_N

COMPRESSION_COLUMNS = (
    "run", "run_id", "cell", "test_object", "recording_sha256", "estimator", "step", "cycle",
    "cycle_in_step", "time_ns", "time", "depth_mm", "raw_peak_force_n", "peak_force_n",
    "reference_force_n", "deviation_n", "deviation_kgf", "raw_deviation_n", "counted",
    "free_air", "causal", "excluded_reason",
)
SUMMARY_COLUMNS = (
    "run", "run_id", "cell", "start", "end", "test_object", "origin", "recording", "sha256",
    "damaged", "step", "depth_mm", "rate_cpm", "count", "stream", "causal", "free_air", "n",
    "mean_dev_n", "mean_dev_kgf", "mean_dev_pct", "u95_n", "u95_kgf", "max_abs_dev_kgf",
    "mean_reference_n", "pass", "pass_guarded", "tolerance_kgf", "excluded", "run_passed",
)


def summary_path(out: Path) -> Path:
    """``week.csv`` → ``week.summary.csv``."""
    return out.with_name(f"{out.stem}.summary{out.suffix}")


def tables(cat: Catalog, run_pks: Sequence[int]) -> tuple[list[dict[str, Any]],
                                                          list[dict[str, Any]]]:
    """(compression rows, summary rows) of these runs, columns as above."""
    details = {pk: cat.detail(pk) for pk in run_pks}
    comp: list[dict[str, Any]] = []
    for p in cat.peaks(list(run_pks)):
        d = details[p["run"]]
        ref = p["reference_force_n"]
        comp.append({
            "run": p["run"], "run_id": d["run_id"], "cell": d["cell"],
            "test_object": d["test_object"], "recording_sha256": d["recording"]["sha256"],
            "estimator": p["estimator"], "step": p["step"], "cycle": p["cycle"],
            "cycle_in_step": p["cycle_in_step"], "time_ns": p["time_ns"],
            "time": iso(p["time_ns"]), "depth_mm": p["depth_mm"],
            "raw_peak_force_n": p["raw_peak_force_n"], "peak_force_n": p["peak_force_n"],
            "reference_force_n": ref,
            "deviation_n": None if ref is None else p["peak_force_n"] - ref,
            "deviation_kgf": None if ref is None else (p["peak_force_n"] - ref) / KGF_N,
            "raw_deviation_n": None if ref is None else p["raw_peak_force_n"] - ref,
            "counted": p["counted"], "free_air": p["free_air"], "causal": p["causal"],
            "excluded_reason": p["excluded_reason"],
        })
    summ: list[dict[str, Any]] = []
    for pk, d in details.items():
        base = {"run": pk, "run_id": d["run_id"], "cell": d["cell"], "start": d["start"],
                "end": d["end"], "test_object": d["test_object"], "origin": d["origin"],
                "recording": d["recording"]["name"], "sha256": d["recording"]["sha256"],
                "damaged": d["recording"]["damaged"],
                "tolerance_kgf": d["report"]["tolerance_kgf"], "run_passed": d["passed"]}
        scopes: list[tuple[dict[str, Any] | None, list[dict[str, Any]]]] = [(None, d["results"])]
        scopes += [(st, st["results"]) for st in d["procedure"]]
        for st, results in scopes:
            for r in results:
                row = {**base, "step": None if st is None else st["step"],
                       "depth_mm": None if st is None else st["depth_mm"],
                       "rate_cpm": None if st is None else st["rate_cpm"],
                       "count": None if st is None else st["count"]}
                row.update({k: r.get(k) for k in SUMMARY_COLUMNS if k in r})
                summ.append(row)
    return comp, summ


def write_csv(path: Path, rows: list[dict[str, Any]], columns: Sequence[str]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(columns), extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: "" if r.get(k) is None else r.get(k) for k in columns})


def write_parquet(path: Path, rows: list[dict[str, Any]], columns: Sequence[str]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pylist([{k: r.get(k) for k in columns} for r in rows],
                                 schema=_arrow_schema(columns, rows))
    pq.write_table(table, path)


def _arrow_schema(columns: Sequence[str], rows: list[dict[str, Any]]) -> Any:
    """Column types from the values (a column of only nulls is a string column)."""
    import pyarrow as pa

    fields = []
    for k in columns:
        vals = [r.get(k) for r in rows if r.get(k) is not None]
        if vals and all(isinstance(v, bool) for v in vals):
            t = pa.bool_()
        elif vals and all(isinstance(v, int) and not isinstance(v, bool) for v in vals):
            t = pa.int64()
        elif vals and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                          for v in vals):
            t = pa.float64()
        else:
            t = pa.string()
        fields.append(pa.field(k, t))
    return pa.schema(fields)


def export(cat: Catalog, run_pks: Sequence[int], out: Path, fmt: str) -> tuple[Path, Path]:
    """Write both tables; returns (compressions file, summary file)."""
    comp, summ = tables(cat, run_pks)
    out.parent.mkdir(parents=True, exist_ok=True)
    writer = write_parquet if fmt == "parquet" else write_csv
    writer(out, comp, COMPRESSION_COLUMNS)
    writer(summary_path(out), summ, SUMMARY_COLUMNS)
    return out, summary_path(out)


__all__ = ["COMPRESSION_COLUMNS", "SUMMARY_COLUMNS", "export", "summary_path", "tables",
           "write_csv", "write_parquet"]
