"""The load cell's settling identified from a spring step: what was put into synthetic data
(relaxation, the box's two-stage low-pass, noise, the arm ringing after the press), found with
its uncertainty; the simulated cell's step gives its own settling back."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import lfilter

from loadcomp.calibration.settling import identify_settling
from loadcomp.processing.loadcell import stage_hz
from loadcomp.processing.offline import NodeInputs
from loadcomp.processing.streams import PoseChunk, WrenchChunk


def _quintic(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x ** 3 * (10 - 15 * x + 6 * x * x)


def _step_inputs(rho: float, tau: float, seed: int = 0, hold_s: float = 18.0,
                 ring_n: float = 12.0, creep: tuple[float, float] | None = None) -> NodeInputs:
    """Free air 4 s, a 0.25 s press of 50 mm into a 15.6 N/mm spring, a hold, the release, 8 s:
    EGM at 250 Hz, the box at 7 kHz (the relaxation and, if given, the creep (ρ_c, τ_c), lost
    in parallel; 2 × 8 Hz low-pass, noise) sampled at 1 kHz."""
    rng = np.random.default_rng(seed)
    t_press, move = 4.0, 0.25
    t_rel = t_press + move + hold_s
    dur = t_rel + move + 8.0
    m = np.arange(int(dur * 7000))
    t = m / 7000.0
    depth = 50.0 * (_quintic((t - t_press) / move) - _quintic((t - t_rel) / move))
    f = -60.0 + 15.6 * depth  # the load at the sensing plane, N
    for t0, sign in ((t_press + move, 1.0), (t_rel + move, -1.0)):  # the arm rings, 8 Hz
        dt = t - t0
        ring = np.exp(-4.0 * np.maximum(dt, 0.0)) * np.sin(2 * np.pi * 8 * dt)
        f += np.where(dt > 0, sign * ring_n * ring, 0.0)
    lost = np.zeros_like(f)
    for r, tc in [(rho, tau)] + ([creep] if creep else []):
        a = 1.0 - math.exp(-1.0 / (7000.0 * tc))
        lost += lfilter([a * r], [1.0, a - 1.0], f, zi=[(1 - a) * r * f[0]])[0]
    g = 1.0 / (1.0 - rho - (creep[0] if creep else 0.0)) * (f - lost) + \
        rng.normal(0.0, 0.6, len(f))
    al = 1.0 - math.exp(-2 * math.pi * stage_hz(8.0, 2) / 7000.0)
    for _ in range(2):
        g = lfilter([al], [1.0, al - 1.0], g, zi=[(1 - al) * g[0]])[0]
    pick = np.arange(0, len(m), 7)
    seq = (pick + 5000).astype(np.int64)
    recv = (seq * 1_000_000_000 // 7000 + 300_000).astype(np.int64)
    y = g[pick] + rng.normal(0.0, 0.01, len(pick))
    n = len(pick)
    w = WrenchChunk(np.arange(1, n + 1, dtype=np.int64), recv, recv, seq, y,
                    np.zeros(n, np.int64), np.zeros(n, np.int64))
    k = np.arange(int(dur / 0.004))
    tp = k * 0.004
    z = 620.0 - 50.0 * (_quintic((tp - t_press) / move) - _quintic((tp - t_rel) / move))
    z = z + rng.normal(0.0, 0.002, len(k))
    pr = (np.rint(tp * 1e9) + 5000 * 1_000_000_000 // 7000).astype(np.int64)
    pose = PoseChunk(k + 1, pr, pr, z, np.zeros(len(k), np.int64))
    return NodeInputs(pose, w, [])


@pytest.mark.parametrize(("rho", "tau"), [(0.0032, 1.5), (0.006, 0.6), (0.002, 3.5)])
def test_the_settling_is_found_with_its_uncertainty(rho: float, tau: float) -> None:
    fit = identify_settling(_step_inputs(rho, tau))
    assert abs(fit.fraction - rho) < 3 * fit.u_fraction and fit.u_fraction < 0.15 * rho
    assert abs(fit.time_s - tau) < 3 * fit.u_time_s and fit.u_time_s < 0.15 * tau
    h = fit.hold
    assert 0.5 < h.start_s < 2.5  # the arm's ringing is left out
    assert h.rms_n < 0.3 * h.rms_none_n  # the model explains the hold
    assert fit.step_n == pytest.approx(15.6 * 50.0, rel=0.02)
    assert fit.release is not None  # the check on the opposite step (8 s: for τ ≪ 8 s)
    if tau < 2.0:
        assert abs(fit.release.fraction - rho) < 0.25 * rho
    assert fit.creep_fraction is None and fit.creep_time_s is None  # 18 s: not resolved


def test_a_long_hold_gives_the_creep_beside_the_settling() -> None:
    creep = (0.0006, 90.0)
    fit = identify_settling(_step_inputs(0.0032, 1.5, seed=4, hold_s=300.0, creep=creep))
    assert fit.creep_fraction is not None and fit.u_creep_fraction is not None
    assert fit.creep_time_s is not None and fit.u_creep_time_s is not None
    assert abs(fit.creep_fraction - creep[0]) < 3 * fit.u_creep_fraction
    assert fit.u_creep_fraction < 0.15 * creep[0]
    assert abs(fit.creep_time_s - creep[1]) < 3 * fit.u_creep_time_s
    assert fit.u_creep_time_s < 0.2 * creep[1]
    assert abs(fit.fraction - 0.0032) < 3 * fit.u_fraction
    assert abs(fit.time_s - 1.5) < 3 * fit.u_time_s
    assert fit.hold.end_s > 290.0 and fit.hold.rms_n < 0.05  # the whole hold, to the noise
    # a hold without creep: none found
    none = identify_settling(_step_inputs(0.0032, 1.5, seed=5, hold_s=300.0))
    assert none.creep_fraction is not None and none.u_creep_fraction is not None
    assert none.creep_fraction < 3 * none.u_creep_fraction + 2e-5


def test_no_settling_is_found_where_there_is_none_and_a_run_without_a_hold_is_refused() -> None:
    fit = identify_settling(_step_inputs(0.0, 1.0))
    assert fit.fraction < 3 * fit.u_fraction + 1e-4
    short = _step_inputs(0.003, 1.5, hold_s=2.0)
    with pytest.raises(ValueError, match="hold"):
        identify_settling(short)


def test_the_simulated_cells_step_gives_its_settling_back() -> None:
    from loadcomp.analysis.simulate import case_session, simulate_session
    from loadcomp.runtime.config import PipelineConfig

    cfg = PipelineConfig.model_validate({})
    params = case_session("calibration-step", 1002, cfg)
    fit = identify_settling(simulate_session(params, cfg, with_raw=False).inputs)
    # the cell's settling and, over the 5 min hold, its slow creep
    assert abs(fit.fraction - params.ft_relax_fraction) < 3 * fit.u_fraction
    assert abs(fit.time_s - params.ft_relax_time_s) < 3 * fit.u_time_s
    assert fit.u_fraction < 0.2 * fit.fraction
    assert fit.creep_fraction is not None and fit.u_creep_fraction is not None
    assert fit.creep_time_s is not None and fit.u_creep_time_s is not None
    assert abs(fit.creep_fraction - params.ft_creep_fraction) < 3 * fit.u_creep_fraction
    assert abs(fit.creep_time_s - params.ft_creep_time_s) < 3 * fit.u_creep_time_s
    assert fit.u_creep_fraction < 0.2 * fit.creep_fraction
