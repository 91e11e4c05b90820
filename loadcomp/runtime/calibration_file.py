"""The cell's calibration file (``compensator.calibration:`` in ``pipeline.yaml``).

Written by ``loadcomp calibrate`` from the cell's own measurements (the static spring test, the
calibration procedure's free-air recording and its spring step); read by the node's settings
(:meth:`loadcomp.processing.settings.NodeSettings.from_config`). Every figure is what was
measured; ``provenance`` says where each came from (recording, fit, uncertainty, residual).
Units in the names: s, Hz, N, mm, kg; delays in EGM samples of ``egm_period_s``.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ConfigDict, Field

from loadcomp.runtime.files import read_text


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class SettlingSection(_Strict):
    """The gauges' settling (or creep) after a load change (first-order relaxation: the reading
    responds at once, then loses ``fraction`` of the change with the time constant ``time_s``),
    fitted on the calibration procedure's spring step."""

    fraction: float = Field(ge=0, lt=0.2, description="fraction ρ of a load change lost, 1")
    time_s: float = Field(gt=0, description="its time constant τ, s (box clock)")


class LoadCellSection(_Strict):
    gain: float = Field(gt=0, description="load-cell reading / reference scale (static test)")
    offset_n: float = 0.0
    filter_hz: float | None = Field(
        gt=0, description="−3 dB cutoff of the box's low-pass (identified; null: none)")
    filter_stages: int = Field(1, ge=1, le=4, description="first-order sections (identified)")
    regularise_hz: float | None = Field(
        None, gt=0, description="first-order section after each inverted one, Hz")
    settling: SettlingSection | None = Field(
        None, description="the gauges' settling, inverted (identified; null: not inverted)")
    creep: SettlingSection | None = Field(
        None, description="the gauges' slow creep, inverted after the settling (identified on "
                          "a hold long enough to resolve it; null: not inverted)")


class ArmSection(_Strict):
    f_hz: float = Field(gt=0, description="the arm's dominant mode, Hz (free-air fit)")
    zeta: float = Field(gt=0, description="its damping ratio")


class AccelerometerSection(_Strict):
    """The tool accelerometer's mounting, from the calibration run's stationary stretch."""

    axis: tuple[float, float, float] = Field(
        description="unit vector, in the sensor's frame, of the specific force at rest: the "
                    "tool axis, up (the sensor's z when mounted straight)")


class CalibrationFile(_Strict):
    """What ``loadcomp calibrate`` writes (module docstring)."""

    cell: str = "cell1"
    egm_period_s: float = Field(gt=0, description="EGM cycle on the host clock, s")
    loadcell: LoadCellSection
    compliance_table: list[tuple[float, float]] = Field(
        min_length=1, description="(force N, arm deflection mm) from the static tests")
    tool_mass_kg: float = Field(gt=0, description="the tare's mass on the calibration run")
    arm: ArmSection
    accelerometer: AccelerometerSection | None = Field(
        None, description="the tool accelerometer's axis (identified when the calibration run "
                          "recorded it; null: the sensor's z)")
    delays_samples: dict[str, float] = Field(
        default_factory=dict, description="matching delay per estimator label, EGM samples")
    provenance: dict[str, Any] = Field(default_factory=dict)


def file_sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def parse_calibration(text: str, source: str) -> CalibrationFile:
    """A calibration file's content (ValueError naming ``source`` if it is bad)."""
    try:
        return CalibrationFile.model_validate(yaml.safe_load(text))
    except (yaml.YAMLError, ValueError) as e:
        raise ValueError(f"calibration file {source}: {e}") from e


def load_calibration(path: Path) -> CalibrationFile:
    """The calibration file at ``path`` (ValueError with the file's name if it is bad)."""
    return parse_calibration(read_text(path, "calibration file"), str(path))


def dump_calibration(cal: CalibrationFile, path: Path) -> None:
    """Write ``cal`` as YAML (with a header saying what wrote it)."""
    head = ("# loadcomp calibration: written by `loadcomp calibrate` from the cell's own "
            "measurements.\n# compensator.calibration in pipeline.yaml points here.\n")
    body = yaml.safe_dump(cal.model_dump(mode="json"), sort_keys=False, allow_unicode=True,
                          width=100)
    path.write_text(head + body)


__all__ = ["AccelerometerSection", "ArmSection", "CalibrationFile", "LoadCellSection",
           "SettlingSection", "dump_calibration", "file_sha256", "load_calibration",
           "parse_calibration"]
