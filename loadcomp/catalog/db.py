"""Where the catalog lives and which schema it has: URLs, credentials, engines, migrations.

- **URL**: ``catalog.url`` of the pipeline (any SQLAlchemy URL, e.g.
  ``postgresql+psycopg://loadcomp@db.lab/catalog``), else the SQLite file ``catalog.sqlite`` in
  ``recorder.directory``. A plain path given on the command line means an SQLite file.
- **Credentials**: never in the URL (the config refuses one); the password comes from
  ``catalog.password_file`` or the variable ``catalog.password_env`` and is set on the URL
  object only, so every printed form (:func:`display_url`) hides it.
- **SQLite**: WAL journal and a 30 s busy timeout, so two writers (two cells, or a desk adding
  files while a run ends) wait for each other instead of failing.
- **Schema**: Alembic revisions in ``migrations/versions``. A new (empty) database is created at
  the head revision; a catalog at an older revision is refused with the command that migrates it
  (:class:`SchemaError`); ``loadcomp catalog migrate`` (:func:`migrate`) upgrades it.
"""

from __future__ import annotations

import sqlite3
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import sqlalchemy as sa
from alembic import command
from alembic.config import Config
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from sqlalchemy.engine import URL, Engine, make_url

from loadcomp.runtime.config import CatalogSettings, PipelineConfig

MIGRATIONS = Path(__file__).resolve().parent / "migrations"
SQLITE_NAME = "catalog.sqlite"
BUSY_TIMEOUT_S = 30.0


class CatalogError(Exception):
    """The catalog cannot be used as asked (unreachable, not a catalog, bad input)."""


class SchemaError(CatalogError):
    """The catalog's schema is not the one this loadcomp uses; the message says what to run."""


def sqlite_url(path: str | Path) -> URL:
    return URL.create("sqlite", database=str(Path(path).expanduser().resolve()))


def catalog_url(cfg: PipelineConfig, override: str | None = None) -> URL:
    """The catalog's URL with its password (from file or environment) set, not printed.

    ``override``: a URL or an SQLite file path (the ``--catalog`` option)."""
    if override:
        if "://" not in override:
            return sqlite_url(override)
        url = make_url(override)
        if url.password:
            raise CatalogError("--catalog: the URL must not hold a password; set "
                               "catalog.password_env or catalog.password_file in the pipeline")
        return _with_password(url, cfg.catalog)
    if cfg.catalog.url is None:
        return sqlite_url(cfg.recorder.directory / SQLITE_NAME)
    return _with_password(make_url(cfg.catalog.url), cfg.catalog)


def _with_password(url: URL, settings: CatalogSettings) -> URL:
    try:
        pw = settings.password()
    except OSError as err:
        raise CatalogError(f"catalog.password_file: {err.strerror or err}") from None
    return url if pw is None else url.set(password=pw)


def display_url(url: URL) -> str:
    """The URL as it may be printed or logged: password masked."""
    return url.render_as_string(hide_password=True)


def make_engine(url: URL) -> Engine:
    """An engine for ``url``; SQLite files get their folder, WAL and a busy timeout."""
    if url.get_backend_name() == "sqlite" and url.database not in (None, "", ":memory:"):
        try:
            Path(url.database).parent.mkdir(parents=True, exist_ok=True)  # type: ignore[arg-type]
        except OSError as err:
            raise CatalogError(f"{url.database}: {err.strerror or err}") from None
        engine = sa.create_engine(url, connect_args={"timeout": BUSY_TIMEOUT_S})

        @sa.event.listens_for(engine, "connect")
        def _pragmas(dbapi_conn: object, _rec: object) -> None:
            # SQLAlchemy's recipe for real SQLite transactions (DDL included): the driver's own
            # implicit BEGIN off, ours in "begin" below
            dbapi_conn.isolation_level = None  # type: ignore[attr-defined]
            cur = dbapi_conn.cursor()  # type: ignore[attr-defined]
            _wal(cur)
            cur.execute("PRAGMA foreign_keys=ON")
            cur.close()

        @sa.event.listens_for(engine, "begin")
        def _begin(conn: sa.Connection) -> None:
            conn.exec_driver_sql(conn.get_execution_options().get(_BEGIN, "BEGIN"))

        return engine
    return sa.create_engine(url, pool_pre_ping=True)


def _wal(cur: Any) -> None:
    """Switch a fresh file to WAL. The switch needs the file to itself and SQLite does not wait
    for it with the busy timeout: two writers opening a new catalog at once retry for as long."""
    deadline = time.monotonic() + BUSY_TIMEOUT_S
    while True:
        try:
            cur.execute("PRAGMA journal_mode=WAL")
            return
        except sqlite3.OperationalError as err:
            if "locked" not in str(err) or time.monotonic() > deadline:
                raise
            time.sleep(0.05)


_BEGIN = "loadcomp_sqlite_begin"
_LOCK_KEY = 0x10AD_C0DE  # PostgreSQL advisory lock: one schema change at a time


@contextmanager
def _schema_lock(engine: Engine) -> Iterator[sa.Connection]:
    """A transaction that holds the database's schema lock: SQLite's write lock (BEGIN
    IMMEDIATE), PostgreSQL's advisory lock; two writers creating or migrating the catalog at
    once take turns, and the second finds the work done."""
    with engine.connect() as conn:
        if conn.dialect.name == "sqlite":
            conn.execution_options(**{_BEGIN: "BEGIN IMMEDIATE"})
        with conn.begin():
            if conn.dialect.name == "postgresql":
                conn.execute(sa.text("SELECT pg_advisory_xact_lock(:k)"), {"k": _LOCK_KEY})
            yield conn


def _alembic(conn: sa.Connection) -> Config:
    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS))
    cfg.attributes["connection"] = conn
    return cfg


def head_revision() -> str:
    head = ScriptDirectory(str(MIGRATIONS)).get_current_head()
    assert head is not None
    return head


def current_revision(engine: Engine) -> str | None:
    with engine.connect() as conn:
        return MigrationContext.configure(conn).get_current_revision()


def known_revisions() -> list[str]:
    """Every revision, oldest first."""
    return [r.revision for r in reversed(list(ScriptDirectory(str(MIGRATIONS)).walk_revisions()))]


@dataclass(frozen=True)
class SchemaState:
    current: str | None
    head: str
    tables: bool  # the database has tables at all

    @property
    def ok(self) -> bool:
        return self.current == self.head


def schema_state(engine: Engine) -> SchemaState:
    try:
        with engine.connect() as conn:
            current = MigrationContext.configure(conn).get_current_revision()
            tables = bool(sa.inspect(conn).get_table_names())
    except sa.exc.OperationalError as err:
        raise CatalogError(f"cannot open the catalog {display_url(engine.url)}: "
                           f"{_first_line(err)}") from None
    return SchemaState(current, head_revision(), tables)


def _first_line(err: BaseException) -> str:
    text = str(getattr(err, "orig", None) or err)
    return text.strip().splitlines()[0] if text.strip() else type(err).__name__


def migrate(engine: Engine, revision: str = "head", *, only_if_empty: bool = False
            ) -> tuple[str | None, str]:
    """Upgrade the catalog to ``revision`` under the schema lock; returns (before, after).
    ``only_if_empty``: create a new catalog, leave one that is there (made meanwhile) alone."""
    schema_state(engine)  # a clear error when the database cannot be reached
    with _schema_lock(engine) as conn:
        before = MigrationContext.configure(conn).get_current_revision()
        if not only_if_empty or (before is None and not sa.inspect(conn).get_table_names()):
            command.upgrade(_alembic(conn), revision)
    return before, schema_state(engine).current or ""


def ensure_schema(engine: Engine, *, create: bool = True) -> None:
    """Create a new catalog at the head revision, accept one at the head, refuse anything else
    with what to do (:class:`SchemaError`)."""
    st = schema_state(engine)
    if st.ok:
        return
    where = display_url(engine.url)
    if st.current is None and not st.tables:
        if not create:
            raise SchemaError(f"{where}: no catalog there yet")
        migrate(engine, only_if_empty=True)
        if schema_state(engine).ok:
            return
        st = schema_state(engine)  # someone made something else of it meanwhile
    if st.current is None:
        raise SchemaError(f"{where} holds tables but is not a loadcomp catalog "
                          "(no Alembic revision); give another catalog.url")
    if st.current not in known_revisions():
        raise SchemaError(f"{where} is at schema revision {st.current}, newer than this loadcomp "
                          f"knows (head {st.head}): update loadcomp")
    raise SchemaError(f"{where} is at schema revision {st.current}; this loadcomp needs "
                      f"{st.head}: run `loadcomp catalog migrate` (with the same --config or "
                      "--catalog) to upgrade it")


__all__ = ["CatalogError", "SchemaError", "SchemaState", "catalog_url", "current_revision",
           "display_url", "ensure_schema", "head_revision", "known_revisions", "make_engine",
           "migrate", "schema_state", "sqlite_url"]
