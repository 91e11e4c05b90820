"""The delay fit: the coarse-to-fine search finds the fine grid's minimum."""

from __future__ import annotations

import numpy as np
import pytest

from loadcomp.calibration.delay import identify_delay
from loadcomp.processing.pairing import interp

TS = 4.032e-3


def _free_air(delay_samples: float, seed: int) -> tuple[np.ndarray, ...]:
    """Poses at the EGM period, an estimate a(τ) (mm/s²), and force samples at 1 kHz that see
    the tool's acceleration ``delay_samples`` later, with noise (N)."""
    rng = np.random.default_rng(seed)
    tau = np.arange(2500, dtype=np.int64) * int(TS * 1e9)
    t = tau * 1e-9
    a = 8000 * np.sin(2 * np.pi * 1.8 * t) + 1500 * np.sin(2 * np.pi * 11 * t + 0.3)
    t_f = np.arange(100_000_000, int(tau[-1]) - 300_000_000, 1_000_000, dtype=np.int64)
    m = 1.9
    f = -m * 1e-3 * interp(t_f + np.int64(round(delay_samples * TS * 1e9)), tau, a)
    return t_f, f + rng.normal(0, 0.3, len(f)), m, tau, a


def _brute(t_f, f, m, tau, a, lo=-5.0, hi=40.0, step=0.05) -> float:
    grid = np.arange(lo, hi + 1e-9, step)
    cost = np.array([np.mean((f + interp(t_f + np.int64(round(d * TS * 1e9)), tau, a)
                              * 1e-3 * m) ** 2) for d in grid])
    k = int(np.argmin(cost))
    c0, c1, c2 = cost[k - 1], cost[k], cost[k + 1]
    return float(grid[k] + 0.5 * step * (c0 - c2) / (c0 - 2 * c1 + c2))


@pytest.mark.parametrize(("delay", "seed"), [(0.0, 1), (7.37, 2), (23.9, 3), (38.2, 4)])
def test_the_delay_is_the_fine_grids_minimum(delay: float, seed: int) -> None:
    t_f, f, m, tau, a = _free_air(delay, seed)
    fit = identify_delay("x", t_f, f, m, tau, a, TS)
    assert fit.delay_samples == _brute(t_f, f, m, tau, a)
    assert fit.delay_samples == pytest.approx(delay, abs=0.05)
    assert fit.delay_s == pytest.approx(fit.delay_samples * TS)
    assert fit.rms_n == pytest.approx(0.3, rel=0.1)
