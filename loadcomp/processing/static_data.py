"""The static spring test's data: the instruments' type B figures and the rows of a test.

:func:`load_static_csv` reads the lab's CSV (one row per repetition: robot depth, interferometer
depth, scale and load cell); :mod:`loadcomp.processing.static_test` evaluates it. Depths mm, scale
and load cell kgf, ``g`` = 9.81 m/s² (the lab's convention, :data:`G_M_S2`).
"""


from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import BaseModel, ConfigDict, Field

G_M_S2 = 9.81
"""Acceleration of gravity used by the lab, m/s² (so m·g is in N for m in kg)."""

COVERAGE_FACTOR = 2.0
"""Coverage factor k_p of the expanded uncertainty (GUM §6.2)."""

COLUMNS: tuple[str, ...] = (
    "robot_depth_mm",
    "interferometer_depth_mm",
    "scale_kgf",
    "loadcell_kgf",
)
"""Required CSV header (any order)."""

DepthSource = Literal["interferometer", "robot"]
DEPTH_SOURCES: tuple[DepthSource, ...] = ("interferometer", "robot")

FloatArray = NDArray[np.float64]
_SQRT3 = math.sqrt(3.0)


class StaticDataError(ValueError):
    """The static-test data cannot be used (missing file, bad header, bad cell, ...)."""


class Instruments(BaseModel):
    """Type B figures of the instruments (defaults: the lab's certificates).

    All figures are half-widths or resolutions of rectangular distributions; see the module
    docstring for how each becomes a standard uncertainty.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    scale_resolution_kg: float = Field(default=0.01, ge=0, description="scale resolution r, kg")
    scale_deviation_kg: float = Field(
        default=0.043, ge=0, description="scale deviation half-width at scale_deviation_at_kg, kg"
    )
    scale_deviation_at_kg: float = Field(
        default=150.0, gt=0, description="load at which scale_deviation_kg is certified, kg"
    )
    interferometer_deviation_ppm: float = Field(
        default=1.0, ge=0, description="interferometer deviation half-width, ppm of reading"
    )
    interferometer_resolution_mm: float = Field(
        default=0.001, ge=0, description="interferometer resolution r, mm"
    )
    robot_resolution_mm: float = Field(
        default=0.01, ge=0, description="robot depth resolution r, mm"
    )
    robot_deviation_mm: float = Field(
        default=0.0,
        ge=0,
        description="robot depth deviation half-width (e.g. repeatability spec), mm",
    )

    def scale_deviation_half_width_kg(self, mass_kg: float) -> float:
        """Half-width a of the scale deviation at ``mass_kg``: proportional to the load, kg."""
        return self.scale_deviation_kg * abs(mass_kg) / self.scale_deviation_at_kg


@dataclass(frozen=True)
class StaticRows:
    """The repetitions of one static test, one array element per repetition."""

    robot_depth_mm: FloatArray
    interferometer_depth_mm: FloatArray
    scale_kgf: FloatArray
    loadcell_kgf: FloatArray
    source: str = ""

    def __post_init__(self) -> None:
        lengths = {len(self.column(name)) for name in COLUMNS}
        if len(lengths) != 1:
            raise StaticDataError(f"columns have different lengths: {sorted(lengths)}")

    @property
    def n(self) -> int:
        """Number of repetitions."""
        return len(self.scale_kgf)

    def column(self, name: str) -> FloatArray:
        """The column named as in the CSV header."""
        value: FloatArray = getattr(self, name)
        return value

    @classmethod
    def from_sequences(
        cls,
        robot_depth_mm: ArrayLike,
        interferometer_depth_mm: ArrayLike,
        scale_kgf: ArrayLike,
        loadcell_kgf: ArrayLike,
        source: str = "",
    ) -> StaticRows:
        """Build from plain sequences (e.g. the compensator's own logs)."""
        return cls(
            robot_depth_mm=np.asarray(robot_depth_mm, dtype=np.float64),
            interferometer_depth_mm=np.asarray(interferometer_depth_mm, dtype=np.float64),
            scale_kgf=np.asarray(scale_kgf, dtype=np.float64),
            loadcell_kgf=np.asarray(loadcell_kgf, dtype=np.float64),
            source=source,
        )


def load_static_csv(path: str | Path) -> StaticRows:
    """Read a static-test CSV (header :data:`COLUMNS`, any order, one row per repetition).

    Blank lines are skipped; cells are stripped. Raises :class:`StaticDataError` for a missing
    file, a wrong header (naming missing and unknown columns), a row with the wrong number of
    cells, a non-numeric or non-finite cell (naming line and column), fewer than 2 rows, and a
    zero or negative depth or scale reading.
    """
    p = Path(path)
    if not p.is_file():
        raise StaticDataError(f"file not found: {p}")
    try:
        text = p.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise StaticDataError(f"cannot read {p}: {exc}") from exc

    lines = [(i, line) for i, line in enumerate(text.splitlines(), start=1) if line.strip()]
    if not lines:
        raise StaticDataError(f"{p}: empty file (expected header {','.join(COLUMNS)})")
    records = list(csv.reader([line for _, line in lines]))
    header = [cell.strip() for cell in records[0]]
    missing = [c for c in COLUMNS if c not in header]
    unknown = [c for c in header if c not in COLUMNS]
    duplicated = sorted({c for c in header if header.count(c) > 1})
    if missing or unknown or duplicated:
        parts = []
        if missing:
            parts.append("missing column(s): " + ", ".join(missing))
        if unknown:
            parts.append("unknown column(s): " + ", ".join(repr(c) for c in unknown))
        if duplicated:
            parts.append("duplicated column(s): " + ", ".join(duplicated))
        raise StaticDataError(
            f"{p}: wrong header ({'; '.join(parts)}); expected {','.join(COLUMNS)}"
        )

    values: dict[str, list[float]] = {c: [] for c in COLUMNS}
    for (lineno, _), record in zip(lines[1:], records[1:], strict=True):
        if len(record) != len(header):
            raise StaticDataError(
                f"{p}: line {lineno} has {len(record)} cell(s), expected {len(header)}"
            )
        for name, cell in zip(header, record, strict=True):
            raw = cell.strip()
            try:
                v = float(raw)
            except ValueError:
                raise StaticDataError(
                    f"{p}: line {lineno}, column {name}: {raw!r} is not a number"
                ) from None
            if not math.isfinite(v):
                raise StaticDataError(
                    f"{p}: line {lineno}, column {name}: {raw!r} is not a finite number"
                )
            if name != "loadcell_kgf" and v <= 0:
                what = "depth" if name.endswith("_mm") else "scale reading"
                raise StaticDataError(
                    f"{p}: line {lineno}, column {name}: {what} must be > 0, got {raw}"
                )
            values[name].append(v)

    n = len(values[COLUMNS[0]])
    if n < 2:
        raise StaticDataError(
            f"{p}: {n} data row(s); at least 2 repetitions are needed for a type A uncertainty"
        )
    return StaticRows.from_sequences(**values, source=str(p))


# --------------------------------------------------------------------------------------------
# Evaluation


