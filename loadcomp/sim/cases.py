"""Named test cases: ``<object>-<depth>mm-<rate>cpm[-<count>x]``.

``object`` is ``free`` (free air), ``TA22``, ``TA48`` or ``custom`` (the base params' custom
spring), case-insensitive; depth in mm and rate in compressions/min may have decimals; the
optional count defaults to 60 compressions. Examples: ``TA22-50mm-120cpm``, ``TA48-50mm-80cpm``,
``free-80mm-100cpm``, ``custom-70mm-100cpm-10x``.
"""

from __future__ import annotations

import re

from loadcomp.sim.params import CellParams, ProcedureStep

_CASE = re.compile(
    r"^(?P<obj>free|ta22|ta48|custom)-(?P<depth>\d+(?:\.\d+)?)mm-(?P<rate>\d+(?:\.\d+)?)cpm"
    r"(?:-(?P<count>\d+)x)?$", re.IGNORECASE)
_OBJECTS = {"free": "free", "ta22": "TA22", "ta48": "TA48", "custom": "custom"}

DEFAULT_COUNT = 60
"""Compressions per case when the name gives no count."""


def case_params(name: str, base: CellParams | None = None) -> CellParams:
    """Params for case ``name`` (one procedure step), other fields from ``base`` (or defaults).

    Raises ValueError for a malformed name.
    """
    m = _CASE.match(name.strip())
    if m is None:
        raise ValueError(f"bad case name {name!r}: expected e.g. 'TA22-50mm-120cpm', "
                         "'free-80mm-100cpm' or 'TA48-50mm-80cpm-30x'")
    step = ProcedureStep(depth_mm=float(m["depth"]), rate_cpm=float(m["rate"]),
                         count=int(m["count"]) if m["count"] else DEFAULT_COUNT)
    b = base if base is not None else CellParams()
    return CellParams.model_validate(
        {**b.model_dump(), "test_object": _OBJECTS[m["obj"].lower()], "procedure": (step,)})


def case_name(obj: str, depth_mm: float, rate_cpm: float, count: int = DEFAULT_COUNT) -> str:
    """Canonical name of a case (inverse of :func:`case_params`)."""
    suffix = "" if count == DEFAULT_COUNT else f"-{count}x"
    return f"{obj}-{depth_mm:g}mm-{rate_cpm:g}cpm{suffix}"


VALIDATION_RATES_CPM = (80.0, 100.0, 120.0)
VALIDATION_SETUPS = (("free", 50.0), ("free", 80.0), ("TA22", 50.0), ("TA22", 80.0),
                     ("TA48", 50.0))


def validation_cases() -> list[str]:
    """The lab's validation list: free air 50/80 mm, TA22 50/80 mm, TA48 50 mm, each at
    80/100/120 cpm, 60 compressions (15 case names)."""
    return [case_name(o, d, r) for o, d in VALIDATION_SETUPS for r in VALIDATION_RATES_CPM]
