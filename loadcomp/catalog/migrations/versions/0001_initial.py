"""The first catalog schema: recordings, calibrations, runs, steps, results, peaks.

Revision ID: 0001
Revises:
Create Date: 2026-12-17
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0001"
down_revision = None
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "recordings",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("sha256", sa.String(64), nullable=False, unique=True),
        sa.Column("path", sa.Text, nullable=False),
        sa.Column("name", sa.String(255), nullable=False),
        sa.Column("size_bytes", sa.BigInteger, nullable=False),
        sa.Column("role", sa.String(16), nullable=False),
        sa.Column("library", sa.String(255), nullable=False),
        sa.Column("damaged", sa.Boolean, nullable=False),
        sa.Column("recover_json", sa.Text, nullable=True),
        sa.Column("added_ns", sa.BigInteger, nullable=False),
        sa.Column("added_by", sa.String(64), nullable=False),
    )
    op.create_table(
        "calibrations",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("sha256", sa.String(64), nullable=False, unique=True),
        sa.Column("provenance", sa.Text, nullable=False),
        sa.Column("file", sa.Text, nullable=True),
        sa.Column("file_sha256", sa.String(64), nullable=True),
        sa.Column("content_json", sa.Text, nullable=False),
    )
    op.create_table(
        "runs",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("recording_id", sa.Integer,
                  sa.ForeignKey("recordings.id", ondelete="CASCADE"), nullable=False),
        sa.Column("run_id", sa.String(255), nullable=False),
        sa.Column("cell", sa.String(64), nullable=False),
        sa.Column("start_ns", sa.BigInteger, nullable=False),
        sa.Column("end_ns", sa.BigInteger, nullable=True),
        sa.Column("ended", sa.Boolean, nullable=False),
        sa.Column("origin", sa.String(16), nullable=False),
        sa.Column("test_object", sa.String(64), nullable=True),
        sa.Column("software_version", sa.String(64), nullable=False),
        sa.Column("estimators_json", sa.Text, nullable=False),
        sa.Column("calibration_id", sa.Integer, sa.ForeignKey("calibrations.id"), nullable=True),
        sa.Column("tolerance_kgf", sa.Double, nullable=False),
        sa.Column("passed", sa.Boolean, nullable=True),
        sa.Column("config_json", sa.Text, nullable=True),
        sa.Column("report_extra_json", sa.Text, nullable=False),
        sa.UniqueConstraint("recording_id", "run_id", name="uq_runs_recording_run"),
    )
    op.create_index("ix_runs_start", "runs", ["start_ns"])
    op.create_index("ix_runs_cell", "runs", ["cell"])
    op.create_index("ix_runs_run_id", "runs", ["run_id"])
    op.create_table(
        "steps",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("run_pk", sa.Integer, sa.ForeignKey("runs.id", ondelete="CASCADE"),
                  nullable=False),
        sa.Column("step", sa.Integer, nullable=False),
        sa.Column("depth_mm", sa.Double, nullable=False),
        sa.Column("rate_cpm", sa.Double, nullable=False),
        sa.Column("count", sa.Integer, nullable=False),
        sa.Column("start_ns", sa.BigInteger, nullable=False),
        sa.Column("end_ns", sa.BigInteger, nullable=True),
        sa.UniqueConstraint("run_pk", "step", name="uq_steps_run_step"),
    )
    op.create_index("ix_steps_run_pk", "steps", ["run_pk"])
    op.create_table(
        "results",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("run_pk", sa.Integer, sa.ForeignKey("runs.id", ondelete="CASCADE"),
                  nullable=False),
        sa.Column("step", sa.Integer, nullable=True),
        sa.Column("stream", sa.String(64), nullable=False),
        sa.Column("causal", sa.Boolean, nullable=True),
        sa.Column("free_air", sa.Boolean, nullable=False),
        sa.Column("n", sa.Integer, nullable=False),
        sa.Column("mean_dev_n", sa.Double, nullable=True),
        sa.Column("mean_dev_kgf", sa.Double, nullable=True),
        sa.Column("mean_dev_pct", sa.Double, nullable=True),
        sa.Column("u95_n", sa.Double, nullable=True),
        sa.Column("u95_kgf", sa.Double, nullable=True),
        sa.Column("max_abs_dev_kgf", sa.Double, nullable=True),
        sa.Column("mean_reference_n", sa.Double, nullable=True),
        sa.Column("passed", sa.Boolean, nullable=True),
        sa.Column("passed_guarded", sa.Boolean, nullable=True),
        sa.Column("extra_json", sa.Text, nullable=False),
    )
    op.create_index("ix_results_run_pk", "results", ["run_pk"])
    op.create_table(
        "peaks",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("run_pk", sa.Integer, sa.ForeignKey("runs.id", ondelete="CASCADE"),
                  nullable=False),
        sa.Column("estimator", sa.String(64), nullable=False),
        sa.Column("cycle", sa.Integer, nullable=False),
        sa.Column("step", sa.Integer, nullable=False),
        sa.Column("cycle_in_step", sa.Integer, nullable=False),
        sa.Column("time_ns", sa.BigInteger, nullable=False),
        sa.Column("raw_peak_force_n", sa.Double, nullable=False),
        sa.Column("peak_force_n", sa.Double, nullable=False),
        sa.Column("depth_mm", sa.Double, nullable=False),
        sa.Column("reference_force_n", sa.Double, nullable=True),
        sa.Column("counted", sa.Boolean, nullable=False),
        sa.Column("free_air", sa.Boolean, nullable=False),
        sa.Column("causal", sa.Boolean, nullable=False),
    )
    op.create_index("ix_peaks_run_stream", "peaks", ["run_pk", "estimator"])


def downgrade() -> None:
    for table in ("peaks", "results", "steps", "runs", "calibrations", "recordings"):
        op.drop_table(table)
