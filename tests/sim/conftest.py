"""Shared fixtures of the physics tests."""

from __future__ import annotations

import pytest

from loadcomp.sim import CellModel, CellParams, case_params

QUIET = {"ft_noise_n": 0.0, "ft_noise_xy_n": 0.0, "ft_noise_torque_nm": 0.0,
         "ft_noise_post_n": 0.0, "egm_noise_mm": 0.0, "egm_quantum_mm": 0.0,
         "egm_jitter_s": 0.0, "itf_noise_nm": 0.0, "acc_noise_g": 0.0, "acc_resolution_g": 0.0,
         "stroke_repeatability": 0.0}
"""Noise-free load cell, EGM, instruments and strokes."""

BOTTOMING = {"custom_rate_n_mm": 30.0, "custom_free_length_mm": 100.0,
             "custom_solid_length_mm": 40.0}
"""A custom spring that goes solid 59.8 mm below its zero point (1800 N)."""


def make(**kw: object) -> CellParams:
    """CellParams from keyword values (validated)."""
    return CellParams.model_validate(kw)


def quiet(**kw: object) -> CellParams:
    """CellParams without load-cell and EGM noise."""
    return CellParams.model_validate({**QUIET, **kw})


@pytest.fixture(scope="session")
def ta22_model() -> CellModel:
    return CellModel(case_params("TA22-50mm-100cpm"))


@pytest.fixture(scope="session")
def bottoming_model() -> CellModel:
    return CellModel(case_params("custom-70mm-60cpm-12x", make(**BOTTOMING)))
