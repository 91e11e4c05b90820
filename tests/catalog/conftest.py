"""Recordings made by ``loadcomp simulate``'s code (seconds, no sockets) and real databases: an
SQLite file per test, and a PostgreSQL server (the ``pgserver`` wheel: a real ``postgres``
binary, on a Unix socket in a temporary folder) with a fresh database per test."""

from __future__ import annotations

import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from loadcomp.runtime.config import default_pipeline_data

SHORT = "TA22-50mm-100cpm-36x"  # 36 compressions: 6 settling, 30 counted


def simulated(path: Path, *, case: str = SHORT, seed: int = 1, cell: str = "cell1",
              procedure: list[dict[str, Any]] | None = None, **sections: Any) -> Path:
    """A recording as a live run of ``case`` would make it (loadcomp.analysis.simulate). The
    verdict is the catalog's input here, not its subject: a wide tolerance passes every run
    unless ``peaks={"tolerance_kgf": …}`` says otherwise, and one estimator (``diff``) keeps
    the counts readable (36 peaks a run) unless ``estimator={…}`` says otherwise."""
    from loadcomp.analysis.simulate import case_session, simulate
    from loadcomp.commands.pipeline import parse_pipeline
    from loadcomp.processing.node import NodeSettings
    from loadcomp.sim.params import ProcedureStep

    data = default_pipeline_data()
    data["cell"] = cell
    sections = {"peaks": {"tolerance_kgf": 5.0}, "estimator": {"estimators": [{"name": "diff"}]},
                **sections}
    for k, v in sections.items():
        data[k] = {**data.get(k, {}), **v}
    cfg = parse_pipeline(data)
    params = case_session(case, seed, cfg)
    if procedure is not None:
        params = params.model_copy(update={"procedure": tuple(ProcedureStep(**s)
                                                              for s in procedure)})
    simulate(params, cfg, NodeSettings.from_config(cfg), output=path, case=case)
    return path


@pytest.fixture(scope="session")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A few recordings shared by the tests (read-only): one run each."""
    d = tmp_path_factory.mktemp("rec")
    return {
        "ta22": simulated(d / "ta22.mcap"),
        "free": simulated(d / "free.mcap", case="free-50mm-100cpm-36x", seed=2),
        "two_steps": simulated(d / "two_steps.mcap", seed=3, procedure=[
            {"depth_mm": 50, "rate_cpm": 100, "count": 34},
            {"depth_mm": 60, "rate_cpm": 120, "count": 34}]),
        "cellB": simulated(d / "cellB.mcap", cell="cellB", seed=4,
                           catalog={"test_object": "TA22-B"}),
        "failing": simulated(d / "failing.mcap", seed=5, peaks={"tolerance_kgf": 0.001}),
    }


@pytest.fixture
def sqlite_url(tmp_path: Path) -> str:
    return f"sqlite:///{tmp_path / 'catalog.sqlite'}"


@pytest.fixture(scope="session")
def pg_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Any]:
    import pgserver

    srv = pgserver.get_server(tmp_path_factory.mktemp("pgdata"), cleanup_mode="delete")
    yield srv
    srv.cleanup()


@pytest.fixture
def pg_url(pg_server: Any) -> str:
    """A new, empty database on the test's PostgreSQL server."""
    from sqlalchemy.engine import URL, make_url

    name = f"t_{uuid.uuid4().hex[:12]}"
    pg_server.psql(f"CREATE DATABASE {name};")
    base = make_url(pg_server.get_uri())
    url = URL.create("postgresql+psycopg", username=base.username, database=name,
                     query=base.query)
    return url.render_as_string(hide_password=False)


@pytest.fixture(params=["sqlite", "postgresql"])
def any_url(request: pytest.FixtureRequest) -> str:
    """Each test run against SQLite and against PostgreSQL."""
    name = "sqlite_url" if request.param == "sqlite" else "pg_url"
    return str(request.getfixturevalue(name))
