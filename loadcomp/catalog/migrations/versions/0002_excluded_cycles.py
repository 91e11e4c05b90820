"""Excluded compressions and why: ``peaks.excluded_reason``, ``results.excluded`` and
``results.excluded_reasons_json``, backfilled from the peaks already in the catalog.

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-17
"""

from __future__ import annotations

import json
from collections import Counter, defaultdict

import sqlalchemy as sa
from alembic import op

from loadcomp.catalog.schema import UNCOMPENSATED, exclusion_reason

revision = "0002"
down_revision = "0001"
branch_labels = None
depends_on = None

_peaks = sa.table("peaks", sa.column("id", sa.Integer), sa.column("run_pk", sa.Integer),
                  sa.column("estimator", sa.String), sa.column("step", sa.Integer),
                  sa.column("counted", sa.Boolean), sa.column("reference_force_n", sa.Double),
                  sa.column("excluded_reason", sa.String))
_results = sa.table("results", sa.column("id", sa.Integer), sa.column("run_pk", sa.Integer),
                    sa.column("step", sa.Integer), sa.column("stream", sa.String),
                    sa.column("n", sa.Integer), sa.column("excluded", sa.Integer),
                    sa.column("excluded_reasons_json", sa.Text))


def upgrade() -> None:
    with op.batch_alter_table("peaks") as b:
        b.add_column(sa.Column("excluded_reason", sa.String(64), nullable=True))
    with op.batch_alter_table("results") as b:
        b.add_column(sa.Column("excluded", sa.Integer, nullable=True))
        b.add_column(sa.Column("excluded_reasons_json", sa.Text, nullable=True))
    _backfill(op.get_bind())


def _backfill(conn: sa.Connection) -> None:
    """Every peak gets its reason; every result the count of its stream's excluded peaks (the
    uncompensated row: those of the stream with the most compressions in the statistic, the one
    the report takes the raw peaks from)."""
    # (run, stream, step) → reasons
    reasons: dict[tuple[int, str, int], Counter[str]] = defaultdict(Counter)
    kept: Counter[tuple[int, str, int]] = Counter()
    rows = conn.execute(sa.select(_peaks.c.id, _peaks.c.run_pk, _peaks.c.estimator,
                                  _peaks.c.step, _peaks.c.counted,
                                  _peaks.c.reference_force_n).order_by(_peaks.c.id)).all()
    for pid, run, est, step, counted, ref in rows:
        why = exclusion_reason(bool(counted), ref is not None)
        if why is not None:
            conn.execute(_peaks.update().where(_peaks.c.id == pid).values(excluded_reason=why))
            reasons[(run, est, step)][why] += 1
        else:
            kept[(run, est, step)] += 1
    streams: dict[int, list[str]] = defaultdict(list)
    for run, est, _step in sorted(set(reasons) | set(kept)):
        if est not in streams[run]:
            streams[run].append(est)
    for rid, run, step, stream in conn.execute(
            sa.select(_results.c.id, _results.c.run_pk, _results.c.step, _results.c.stream)).all():
        names = streams.get(run, [])
        if stream == UNCOMPENSATED and names:
            stream = max(names, key=lambda s: sum(v for k, v in kept.items()
                                                  if k[0] == run and k[1] == s))
        total: Counter[str] = Counter()
        for (r, s, st), c in reasons.items():
            if r == run and s == stream and (step is None or st == step):
                total.update(c)
        conn.execute(_results.update().where(_results.c.id == rid).values(
            excluded=sum(total.values()), excluded_reasons_json=json.dumps(dict(sorted(
                total.items())))))


def downgrade() -> None:
    with op.batch_alter_table("results") as b:
        b.drop_column("excluded_reasons_json")
        b.drop_column("excluded")
    with op.batch_alter_table("peaks") as b:
        b.drop_column("excluded_reason")
