"""The catalog's tables (SQLAlchemy 2.x declarative models; the head of the Alembic migrations).

One row per recording (``recordings``: path, size, sha256, what ``recover`` said of a damaged
file) holds zero or more test runs (``runs``: run id, cell, start/end, test object, software
version, estimators, verdict), each with its procedure (``steps``: depth mm, rate cpm, count),
the calibration in force (``calibrations``, shared by every run that used the same one), the
peak-deviation results per step and stream (``results``: what ``loadcomp report`` gives, plus
the excluded compressions and why) and every compression's peak (``peaks``: forces in N,
compression positive; depth in mm).

Times are integer ns since the Unix epoch (UTC), as in the recordings. ``results.step`` NULL is
the whole run (every step pooled: the table of ``loadcomp report``); a number is one step.
``results.stream`` is an estimator's name, or ``uncompensated`` (the raw load-cell peaks).

A change here needs a new revision in ``migrations/versions`` (``tests/catalog`` compares the two).
"""

from __future__ import annotations

from sqlalchemy import (
    BigInteger,
    Boolean,
    Double,
    ForeignKey,
    Index,
    Integer,
    String,
    Text,
    UniqueConstraint,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column

UNCOMPENSATED = "uncompensated"
"""``results.stream`` of the raw (uncompensated) peaks."""
SETTLING = "settling"
"""Excluded: a settling compression of its step (``Peak.counted`` false, ``peaks.count_last``)."""
NO_REFERENCE = "no reference"
"""Excluded: no reference force for the compression (neither truth nor a spring rate)."""


def exclusion_reason(counted: bool, has_reference: bool) -> str | None:
    """Why a compression is left out of its stream's statistic; None: it is in it. The rule of
    :func:`loadcomp.analysis.report.build_report` (counted, with a reference), named."""
    if not counted:
        return SETTLING
    if not has_reference:
        return NO_REFERENCE
    return None


class Base(DeclarativeBase):
    pass


class Recording(Base):
    """One MCAP file, identified by its content (sha256)."""

    __tablename__ = "recordings"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    sha256: Mapped[str] = mapped_column(String(64), unique=True)
    path: Mapped[str] = mapped_column(Text)
    name: Mapped[str] = mapped_column(String(255))
    size_bytes: Mapped[int] = mapped_column(BigInteger)
    role: Mapped[str] = mapped_column(String(16))  # session | run | simulated | replay | unknown
    library: Mapped[str] = mapped_column(String(255))  # the MCAP header's writer
    damaged: Mapped[bool] = mapped_column(Boolean)  # unfinished file: read through recover
    recover_json: Mapped[str | None] = mapped_column(Text)  # what recover said (JSON)
    added_ns: Mapped[int] = mapped_column(BigInteger)
    added_by: Mapped[str] = mapped_column(String(64))  # loadcomp version that catalogued it


class Calibration(Base):
    """The static calibration a run was compensated with (file, hash, provenance)."""

    __tablename__ = "calibrations"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    sha256: Mapped[str] = mapped_column(String(64), unique=True)  # of content_json
    provenance: Mapped[str] = mapped_column(Text)
    file: Mapped[str | None] = mapped_column(Text)
    file_sha256: Mapped[str | None] = mapped_column(String(64))  # when it was catalogued
    content_json: Mapped[str] = mapped_column(Text)


class Run(Base):
    """One test run (TestState ``running`` from rise to fall) in one recording."""

    __tablename__ = "runs"
    __table_args__ = (
        UniqueConstraint("recording_id", "run_id", name="uq_runs_recording_run"),
        Index("ix_runs_start", "start_ns"),
        Index("ix_runs_cell", "cell"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    recording_id: Mapped[int] = mapped_column(ForeignKey("recordings.id", ondelete="CASCADE"))
    run_id: Mapped[str] = mapped_column(String(255), index=True)
    cell: Mapped[str] = mapped_column(String(64))
    start_ns: Mapped[int] = mapped_column(BigInteger)
    end_ns: Mapped[int | None] = mapped_column(BigInteger)
    ended: Mapped[bool] = mapped_column(Boolean)  # the falling TestState is in the recording
    origin: Mapped[str] = mapped_column(String(16))  # live | simulated | replay
    test_object: Mapped[str | None] = mapped_column(String(64))
    software_version: Mapped[str] = mapped_column(String(64))
    estimators_json: Mapped[str] = mapped_column(Text)  # [{name, params, delay_samples}]
    calibration_id: Mapped[int | None] = mapped_column(ForeignKey("calibrations.id"))
    tolerance_kgf: Mapped[float] = mapped_column(Double)
    passed: Mapped[bool | None] = mapped_column(Boolean)  # every estimator, every step
    config_json: Mapped[str | None] = mapped_column(Text)  # the recorded pipeline
    report_extra_json: Mapped[str] = mapped_column(Text)  # report keys without a column


class Step(Base):
    """One procedure step of a run, as the controller announced it (TestState)."""

    __tablename__ = "steps"
    __table_args__ = (UniqueConstraint("run_pk", "step", name="uq_steps_run_step"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    run_pk: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"), index=True)
    step: Mapped[int] = mapped_column(Integer)
    depth_mm: Mapped[float] = mapped_column(Double)
    rate_cpm: Mapped[float] = mapped_column(Double)
    count: Mapped[int] = mapped_column(Integer)
    start_ns: Mapped[int] = mapped_column(BigInteger)
    end_ns: Mapped[int | None] = mapped_column(BigInteger)


class Result(Base):
    """Mean peak deviation of one stream over one step (or the whole run: step NULL)."""

    __tablename__ = "results"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    run_pk: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"), index=True)
    step: Mapped[int | None] = mapped_column(Integer)
    stream: Mapped[str] = mapped_column(String(64))
    causal: Mapped[bool | None] = mapped_column(Boolean)
    free_air: Mapped[bool] = mapped_column(Boolean)
    n: Mapped[int] = mapped_column(Integer)
    mean_dev_n: Mapped[float | None] = mapped_column(Double)
    mean_dev_kgf: Mapped[float | None] = mapped_column(Double)
    mean_dev_pct: Mapped[float | None] = mapped_column(Double)
    u95_n: Mapped[float | None] = mapped_column(Double)
    u95_kgf: Mapped[float | None] = mapped_column(Double)
    max_abs_dev_kgf: Mapped[float | None] = mapped_column(Double)
    mean_reference_n: Mapped[float | None] = mapped_column(Double)
    passed: Mapped[bool | None] = mapped_column(Boolean)
    passed_guarded: Mapped[bool | None] = mapped_column(Boolean)
    extra_json: Mapped[str] = mapped_column(Text)  # report keys without a column
    # revision 0002
    excluded: Mapped[int | None] = mapped_column(Integer)
    excluded_reasons_json: Mapped[str | None] = mapped_column(Text)  # {reason: count}


class PeakRow(Base):
    """One compression's peak as one stream saw it (``loadcomp.proto`` ``Peak``)."""

    __tablename__ = "peaks"
    __table_args__ = (Index("ix_peaks_run_stream", "run_pk", "estimator"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    run_pk: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"))
    estimator: Mapped[str] = mapped_column(String(64))
    cycle: Mapped[int] = mapped_column(Integer)
    step: Mapped[int] = mapped_column(Integer)
    cycle_in_step: Mapped[int] = mapped_column(Integer)
    time_ns: Mapped[int] = mapped_column(BigInteger)
    raw_peak_force_n: Mapped[float] = mapped_column(Double)
    peak_force_n: Mapped[float] = mapped_column(Double)
    depth_mm: Mapped[float] = mapped_column(Double)
    reference_force_n: Mapped[float | None] = mapped_column(Double)
    counted: Mapped[bool] = mapped_column(Boolean)
    free_air: Mapped[bool] = mapped_column(Boolean)
    causal: Mapped[bool] = mapped_column(Boolean)
    # revision 0002
    excluded_reason: Mapped[str | None] = mapped_column(String(64))  # null: in the statistic


__all__ = ["NO_REFERENCE", "SETTLING", "UNCOMPENSATED", "Base", "Calibration", "PeakRow",
           "Recording", "Result", "Run", "Step", "exclusion_reason"]
