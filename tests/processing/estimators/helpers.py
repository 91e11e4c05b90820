"""Helpers shared by the estimator tests."""

from __future__ import annotations

import numpy as np

TS = 0.004


def scaled_close(actual: np.ndarray, expected: np.ndarray, tol: float = 1e-9) -> None:
    """|actual − expected| ≤ tol·max(1, max|expected|) everywhere: the same numbers up to
    rounding (an absolute 1e-9 would ask more than the ~1e-16·|y|/Ts² of the input's own ulp)."""
    actual = np.asarray(actual, dtype=float)
    expected = np.asarray(expected, dtype=float)
    assert actual.shape == expected.shape
    scale = max(1.0, float(np.max(np.abs(expected))) if expected.size else 1.0)
    err = float(np.max(np.abs(actual - expected))) if expected.size else 0.0
    assert err <= tol * scale, f"max error {err:.3g} > {tol:g} × scale {scale:.3g}"


def time_ns(n: int, ts: float = TS) -> np.ndarray:
    return np.round(np.arange(n) * ts * 1e9).astype(np.int64)
