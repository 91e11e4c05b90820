"""Short simulated sessions shared by the node tests (a few seconds of CPU each)."""

from __future__ import annotations

from dataclasses import replace
from functools import lru_cache

from loadcomp.analysis.lab import static_calibration
from loadcomp.analysis.simulate import SimSession, case_session, simulate_session
from loadcomp.processing.estimation import EstimatorConfig
from loadcomp.processing.settings import NodeSettings
from loadcomp.runtime.config import PipelineConfig
from loadcomp.sim import cell_params

CFG = PipelineConfig.model_validate({})


@lru_cache(maxsize=8)
def session(case: str, seed: int = 3) -> SimSession:
    return simulate_session(case_session(case, seed, CFG), CFG)


@lru_cache(maxsize=1)
def calibrated() -> NodeSettings:
    """The pipeline's settings with the simulated static calibration (gain, compliance)."""
    cal = static_calibration(cell_params(CFG))
    st = NodeSettings.from_config(CFG)
    return replace(st, calibration=replace(st.calibration, gain=cal.gain),
                   compliance=cal.compliance())


def estimators(*names: str, rate_cpm: float = 120.0) -> list[EstimatorConfig]:
    return [EstimatorConfig(n, n, (("rate_cpm", rate_cpm),) if n.startswith("harmonic")
                            else ()) for n in names]
