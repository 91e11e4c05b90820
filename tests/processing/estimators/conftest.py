"""Shared fixtures of the estimator tests."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from loadcomp.analysis.study import add_noise, compression_signal

from .helpers import TS, scaled_close


@pytest.fixture
def close() -> Callable[..., None]:
    return scaled_close


@pytest.fixture(scope="session")
def noisy_compression() -> tuple[np.ndarray, np.ndarray]:
    """(t_ns, y_mm): 8 compressions of 80 mm at 110 cpm, 60 dB noise, robot offset +812.5 mm."""
    t, x, _ = compression_signal(80.0, 110.0, 8, TS, 0.5)
    y = add_noise(x, 60.0, np.random.default_rng(7)) + 812.5
    return np.round(t * 1e9).astype(np.int64), y
