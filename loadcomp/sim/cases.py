"""Named test cases: ``<object>-<depth>mm-<rate>cpm[-<count>x]``.

``object`` is ``free`` (free air), ``TA22``, ``TA48`` or ``custom`` (the base params' custom
spring), case-insensitive; depth in mm and rate in compressions/min may have decimals; the
optional count defaults to 60 compressions. Examples: ``TA22-50mm-120cpm``, ``TA48-50mm-80cpm``,
``free-80mm-100cpm``, ``custom-70mm-100cpm-10x``. ``calibration``: the calibration procedure
(:data:`CALIBRATION_STEPS`, free air); ``calibration-step``: its step against the calibration
spring (:data:`CALIBRATION_STEP`, TA22).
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


CALIBRATION_CASE = "calibration"
CALIBRATION_STEPS = (
    ProcedureStep(depth_mm=30.0, rate_cpm=60.0, count=8, pause_s=20.0),
    ProcedureStep(depth_mm=45.0, rate_cpm=140.0, count=12),
    ProcedureStep(depth_mm=60.0, rate_cpm=90.0, count=10),
    ProcedureStep(depth_mm=80.0, rate_cpm=70.0, count=8),
    ProcedureStep(depth_mm=70.0, rate_cpm=130.0, count=12),
    ProcedureStep(depth_mm=80.0, rate_cpm=120.0, count=10),
)
"""The calibration procedure's free-air compressions: the working range of depths (30–80 mm)
and rates (60–140 cpm) in one RAPID table (six rows at most), none of them a validation case (the
identification fits one linear arm mode over all of them, so no single rate dominates), and a
stationary hold of 20 s after the first row (the load cell's noise spectrum: its filter)."""


CALIBRATION_STEP_CASE = "calibration-step"
CALIBRATION_STEP_OBJECT = "TA22"
CALIBRATION_STEP = (
    ProcedureStep(depth_mm=50.0, rate_cpm=120.0, count=1, hold_s=300.0, pause_s=8.0),
)
"""The calibration procedure's step against the spring of the static test (TA22, 50 mm: the
static test's load, ≈ 730 N): one press in 0.25 s, a hold of 300 s, the release in 0.25 s and
8 s at the contact zero point. The hold is what the load cell's settling and creep are
identified from (:mod:`loadcomp.calibration.settling`): §6.2.4 saw the reading respond at once
and settle 3 N below, with no time given — its first 18 s are ≥ 4 time constants for any
settling up to ≈ 4 s (what an operator calls "settled" by eye); the gauges' slow creep
(strain-gauge datasheets: minutes) needs the rest, 5 min resolving time constants up to ≈ 2–3
min (a slower creep shows only as a drift). The pause after the release gives the opposite
step, a check of the same fit."""


def case_params(name: str, base: CellParams | None = None) -> CellParams:
    """Params for case ``name`` (one procedure step; ``calibration``: the calibration
    procedure in free air; ``calibration-step``: its spring step), other fields from ``base``
    (or defaults).

    Raises ValueError for a malformed name.
    """
    b0 = base if base is not None else CellParams()
    if name.strip().lower() == CALIBRATION_CASE:
        return CellParams.model_validate(
            {**b0.model_dump(), "test_object": "free", "procedure": CALIBRATION_STEPS})
    if name.strip().lower() == CALIBRATION_STEP_CASE:
        return CellParams.model_validate(
            {**b0.model_dump(), "test_object": CALIBRATION_STEP_OBJECT,
             "procedure": CALIBRATION_STEP})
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


GENERALISATION_SETUPS = (("TA22", 30.0, 60.0), ("TA22", 65.0, 140.0), ("TA48", 70.0, 90.0),
                         ("TA48", 30.0, 140.0), ("custom", 70.0, 100.0), ("custom", 40.0, 130.0),
                         ("free", 30.0, 60.0), ("free", 65.0, 140.0), ("free", 70.0, 90.0))
"""Cases outside the lab's list for issue-14's check that one calibration holds beyond it: the
working range's ends (30–80 mm, 60–140 cpm; none of the 15 cases' depth–rate pairs), the other
spring (``custom``) and free air."""
GENERALISATION_SEED = 101
"""First seed of the generalisation cases (the 15 cases take 1–15, the calibration 1000–1002)."""


def generalisation_cases() -> list[str]:
    """The generalisation set (:data:`GENERALISATION_SETUPS`, 60 compressions each)."""
    return [case_name(o, d, r) for o, d, r in GENERALISATION_SETUPS]
