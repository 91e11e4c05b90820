"""Schema revisions (Alembic) on SQLite and PostgreSQL: the models are the head of the
migrations, an old catalog is refused with the command that migrates it, and that command
upgrades it in place, keeping every row and filling the new columns."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import sqlalchemy as sa
from alembic import command
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from sqlalchemy.engine import Engine, make_url

from loadcomp.catalog import Catalog, SchemaError
from loadcomp.catalog.db import _alembic, head_revision, known_revisions, make_engine, migrate
from loadcomp.catalog.schema import Base
from tests.helpers import ROOT

TABLES = ("recordings", "calibrations", "runs", "steps", "results", "peaks")


def _engine(url: str) -> Engine:
    return make_engine(make_url(url))


def test_the_models_are_the_head_of_the_migrations(any_url: str) -> None:
    eng = _engine(any_url)
    migrate(eng)
    with eng.connect() as conn:
        diff = compare_metadata(MigrationContext.configure(conn), Base.metadata)
    assert diff == [], diff
    assert known_revisions() == ["0001", "0002"] and head_revision() == "0002"
    with eng.begin() as conn:  # and back down, and up again
        command.downgrade(_alembic(conn), "base")
    assert sa.inspect(eng).get_table_names() == ["alembic_version"]
    migrate(eng)
    assert set(TABLES) <= set(sa.inspect(eng).get_table_names())
    eng.dispose()


def _copy_rows(src: Engine, dst: Engine) -> None:
    """What a catalog of the old schema holds: every row, in the columns it had."""
    s_md, d_md = sa.MetaData(), sa.MetaData()
    s_md.reflect(src)
    d_md.reflect(dst)
    with src.connect() as s, dst.begin() as d:
        for name in TABLES:
            cols = [c.name for c in d_md.tables[name].columns]
            rows = [dict(r._mapping) for r in s.execute(
                sa.select(*[s_md.tables[name].c[c] for c in cols]))]
            if rows:
                d.execute(d_md.tables[name].insert(), rows)
            if dst.dialect.name == "postgresql":  # ids were given: move the sequences on
                d.execute(sa.text(f"SELECT setval(pg_get_serial_sequence('{name}', 'id'), "
                                  f"(SELECT coalesce(max(id), 1) FROM {name}))"))


def test_a_catalog_of_the_first_schema_is_migrated(any_url: str, recordings: dict[str, Path],
                                                   tmp_path: Path) -> None:
    # the same recordings, catalogued by this version (reference) …
    ref_url = f"sqlite:///{tmp_path / 'reference.sqlite'}"
    with Catalog.open(make_url(ref_url)) as ref:
        for name in ("ta22", "two_steps", "free"):
            ref.add_file(recordings[name])
        want_runs = ref.runs()
        want = [ref.detail(r["id"]) for r in want_runs]
        want_peaks = ref.peaks([r["id"] for r in want_runs])
    # … and as a catalog of revision 0001 holds them
    old = _engine(any_url)
    migrate(old, "0001")
    ref_engine = _engine(ref_url)
    _copy_rows(ref_engine, old)
    ref_engine.dispose()
    with old.connect() as conn:
        cols = {c["name"] for c in sa.inspect(conn).get_columns("results")}
    assert "excluded" not in cols

    with pytest.raises(SchemaError, match=r"revision 0001.*loadcomp catalog migrate"):
        Catalog.open(make_url(any_url))
    proc = subprocess.run([sys.executable, "-m", "loadcomp.commands.cli", "catalog", "migrate",
                           "--catalog", any_url], capture_output=True, text=True, cwd=ROOT,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "schema revision 0001 → 0002" in proc.stderr
    old.dispose()

    with Catalog.open(make_url(any_url)) as cat:
        assert cat.runs() == want_runs
        got = [cat.detail(r["id"]) for r in want_runs]
        assert got == want  # excluded counts and reasons backfilled as this version writes them
        assert cat.peaks([r["id"] for r in want_runs]) == want_peaks
        assert cat.add_file(recordings["cellB"]).added  # and it takes new runs
        assert len(cat.runs()) == 4


def test_a_newer_or_foreign_database_is_refused(any_url: str) -> None:
    eng = _engine(any_url)
    migrate(eng)
    with eng.begin() as conn:
        conn.execute(sa.text("UPDATE alembic_version SET version_num = '9999'"))
    with pytest.raises(SchemaError, match="newer than this loadcomp"):
        Catalog(eng)
    with eng.begin() as conn:
        conn.execute(sa.text("DROP TABLE alembic_version"))
    with pytest.raises(SchemaError, match="not a loadcomp catalog"):
        Catalog(eng)
    eng.dispose()
