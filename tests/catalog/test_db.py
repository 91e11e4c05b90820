"""Where the catalog is and how its credentials are handled: the default SQLite file beside the
recordings, URLs without passwords, the password from the environment or a file, never shown."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from sqlalchemy.engine import make_url

from loadcomp.catalog.db import CatalogError, catalog_url, display_url
from loadcomp.runtime.config import ConfigError, PipelineConfig, parse_config
from tests.helpers import ROOT, pipeline_dict


def test_default_is_an_sqlite_file_beside_the_recordings(tmp_path: Path) -> None:
    cfg = PipelineConfig.model_validate({"recorder": {"directory": str(tmp_path / "rec")}})
    url = catalog_url(cfg)
    assert url.get_backend_name() == "sqlite"
    assert url.database == str((tmp_path / "rec" / "catalog.sqlite").resolve())
    assert catalog_url(cfg, "other.sqlite").database == str(Path("other.sqlite").resolve())


def test_a_password_in_the_url_is_refused() -> None:
    with pytest.raises(ConfigError, match="must not hold a password"):
        parse_config({"catalog": {"url": "postgresql+psycopg://lab:secret@db/catalog"}})
    cfg = PipelineConfig.model_validate({})
    with pytest.raises(CatalogError, match="must not hold a password"):
        catalog_url(cfg, "postgresql+psycopg://lab:secret@db/catalog")


def test_the_password_comes_from_the_environment_or_a_file(tmp_path: Path,
                                                          monkeypatch: pytest.MonkeyPatch
                                                          ) -> None:
    base = {"url": "postgresql+psycopg://lab@db.lab/catalog"}
    monkeypatch.setenv("CAT_PW", "s3cret-env")
    cfg = PipelineConfig.model_validate({"catalog": {**base, "password_env": "CAT_PW"}})
    url = catalog_url(cfg)
    assert url.password == "s3cret-env" and "s3cret" not in display_url(url)
    pw = tmp_path / "pw"
    pw.write_text("s3cret-file\n")
    cfg = PipelineConfig.model_validate({"catalog": {**base, "password_file": str(pw)}})
    assert catalog_url(cfg).password == "s3cret-file"
    assert "s3cret" not in cfg.model_dump_json()  # what the recorder stores with a recording
    cfg = PipelineConfig.model_validate({"catalog": {**base, "password_file": str(tmp_path / "x")}})
    with pytest.raises(CatalogError, match="password_file"):
        catalog_url(cfg)


def test_a_postgresql_catalog_from_the_pipeline_never_prints_its_password(
        pg_url: str, tmp_path: Path) -> None:
    url = make_url(pg_url)
    data = pipeline_dict(tmp_path, catalog={"url": pg_url, "password_env": "LOADCOMP_CAT_PW"})
    cfg = tmp_path / "pipeline.yaml"
    cfg.write_text(yaml.safe_dump(data))
    env = {**os.environ, "LOADCOMP_CAT_PW": "pw-that-must-not-show"}

    def cli(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "loadcomp.commands.cli", "catalog", *args,
                               "--config", str(cfg)], capture_output=True, text=True, cwd=ROOT,
                              env=env, timeout=120)

    none = cli("info")  # nothing there yet: reading commands do not create it
    assert none.returncode == 1 and "no catalog there yet" in none.stderr
    made = cli("migrate")
    assert made.returncode == 0 and "(new) → 0002" in made.stderr, made.stderr
    proc = cli("info")
    assert proc.returncode == 0, proc.stderr
    for p in (none, made, proc):
        assert "pw-that-must-not-show" not in p.stdout + p.stderr
    assert f"/{url.database}" in proc.stdout and "***" in proc.stdout
    assert '"runs": 0' in proc.stdout


def test_an_unreachable_database_is_a_clear_error(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-m", "loadcomp.commands.cli", "runs", "--catalog",
                           f"postgresql+psycopg://lab@/catalog?host={tmp_path}"],
                          capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 1
    assert "cannot open the catalog" in proc.stderr and "Traceback" not in proc.stderr
