"""A pipeline file checked through every layer that reads it (``loadcomp check`` and ``run``).

:func:`loadcomp.runtime.config.load_config` checks the structure (types, unknown keys, port
clashes); the estimators (:func:`loadcomp.processing.estimation.check_estimators`) and the simulated
cell (:func:`loadcomp.sim.cell_params`) and the free-air reference file
(:func:`loadcomp.processing.free_air.load_free_air_reference`) are checked by their own layers,
here, before anything starts.
"""

from __future__ import annotations

from pathlib import Path

from loadcomp.processing.estimation import check_estimators
from loadcomp.processing.free_air import load_free_air_reference
from loadcomp.runtime.config import ConfigError, PipelineConfig, load_config, parse_config
from loadcomp.sim import cell_params


def check_pipeline(cfg: PipelineConfig, source: str = "pipeline.yaml") -> PipelineConfig:
    """Raise :class:`ConfigError` for what the layers above the runtime refuse."""
    try:
        check_estimators(cfg.estimator.estimators)
    except ValueError as err:
        raise ConfigError(f"{source}: 1 problem(s)\n  {err}") from None
    try:
        cell_params(cfg)
    except ConfigError as err:
        raise ConfigError(f"{source}: {err}") from None
    if cfg.peaks.free_air_reference is not None:  # the compensator must not fail on it later
        try:
            load_free_air_reference(cfg.peaks.free_air_reference)
        except ValueError as err:
            raise ConfigError(f"{source}: 1 problem(s)\n  peaks.free_air_reference: {err}"
                              ) from None
    return cfg


def load_pipeline(path: Path | str) -> PipelineConfig:
    """Read a pipeline file and check it completely."""
    return check_pipeline(load_config(path), str(path))


def parse_pipeline(data: dict[str, object] | None, source: str = "pipeline.yaml"
                   ) -> PipelineConfig:
    """:func:`load_pipeline` for an already-parsed mapping."""
    return check_pipeline(parse_config(data, source), source)
