"""Identifiers of test runs (file names, the catalog): the cell and the run's UTC start."""

from __future__ import annotations

from datetime import UTC, datetime


def run_id_for(start_ns: int, cell: str) -> str:
    """Identifier of a test run, e.g. ``cell1-20261213T184512Z`` (UTC start time, wall ns)."""
    return f"{cell}-{datetime.fromtimestamp(start_ns / 1e9, UTC):%Y%m%dT%H%M%SZ}"


__all__ = ["run_id_for"]
