"""Fixtures shared by every test package."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.live_runs import default_run, recorder_killed_run, split_run  # noqa: F401 - fixtures
from tests.services.cellproc import Cell


@pytest.fixture
def cell_factory(tmp_path: Path) -> Iterator[Callable[..., Cell]]:
    """``cell_factory(**pipeline_overrides)`` → a router process plus the test's session."""
    cells: list[Cell] = []

    def make(**overrides: Any) -> Cell:
        sub = tmp_path / f"cell{len(cells)}"
        sub.mkdir()
        cell = Cell(sub, **overrides)
        cells.append(cell)
        return cell

    yield make
    for c in cells:
        c.close()
