"""Shared fixtures of the estimator tests."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from loadcomp.study import add_noise, compression_signal

TS = 0.004


def scaled_close(actual: np.ndarray, expected: np.ndarray, tol: float = 1e-9) -> None:
    """|actual − expected| ≤ tol·max(1, max|expected|) everywhere (same numbers up to rounding)."""
    actual = np.asarray(actual, dtype=float)
    expected = np.asarray(expected, dtype=float)
    assert actual.shape == expected.shape
    scale = max(1.0, float(np.max(np.abs(expected))) if expected.size else 1.0)
    err = float(np.max(np.abs(actual - expected))) if expected.size else 0.0
    assert err <= tol * scale, f"max error {err:.3g} > {tol:g} × scale {scale:.3g}"


@pytest.fixture
def close() -> Callable[..., None]:
    return scaled_close


@pytest.fixture(scope="session")
def noisy_compression() -> tuple[np.ndarray, np.ndarray]:
    """(t_ns, y_mm): 8 compressions of 80 mm at 110 cpm, 60 dB noise, robot offset +812.5 mm."""
    t, x, _ = compression_signal(80.0, 110.0, 8, TS, 0.5)
    y = add_noise(x, 60.0, np.random.default_rng(7)) + 812.5
    return np.round(t * 1e9).astype(np.int64), y


def time_ns(n: int, ts: float = TS) -> np.ndarray:
    return np.round(np.arange(n) * ts * 1e9).astype(np.int64)


@pytest.fixture
def tns() -> Callable[..., np.ndarray]:
    return time_ns
