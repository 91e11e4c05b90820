"""The ground of the pipeline configuration: the strict model base, secrets, the default
pipeline."""

from __future__ import annotations

import os
from contextlib import AbstractContextManager
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from pydantic import BaseModel, ConfigDict

LOCALHOST = "127.0.0.1"
ABB_DEFAULT_RWS_PASSWORD = "robotics"
"""ABB's factory password of the IRC5 "Default User": only the simulated cell falls back to it."""
DEFAULT_PIPELINE = "pipeline.yaml"  # package data of loadcomp.runtime: the repo's pipeline.yaml


def default_pipeline_text() -> str:
    """The default pipeline file (the simulated cell), as shipped with the package."""
    return resources.files(__package__).joinpath(DEFAULT_PIPELINE).read_text()


def default_pipeline_file() -> AbstractContextManager[Path]:
    """``with default_pipeline_file() as path:`` a file system path of the default pipeline (the
    child processes read it by path), valid inside the block."""
    return resources.as_file(resources.files(__package__).joinpath(DEFAULT_PIPELINE))


@dataclass(frozen=True, repr=False)
class Secret:
    """A credential and where it came from (``source``: what the log may say; never the value)."""

    value: str
    source: str

    def __repr__(self) -> str:
        return f"Secret(source={self.source!r})"


class MissingSecretError(Exception):
    """A credential the pipeline needs is configured nowhere (message: where to put it)."""


def read_secret(file: Path | None, env: str | None) -> str | None:
    """A secret from a file (stripped) or else an environment variable; None if neither is
    given. OSError when the file cannot be read."""
    if file is not None:
        return file.read_text().strip()
    return os.environ.get(env) if env else None


class Strict(BaseModel):
    """Base of every config section: unknown keys are errors."""

    model_config = ConfigDict(extra="forbid")
