"""The tool accelerometer measured against the load cell: axis, bias and delay, from a free-air
calibration run (what the fusion estimator ``accel_kf`` and ``loadcomp calibrate`` need).

In free air the load cell carries only the tool: its calibrated, de-filtered force is
F_cal = −m·(a + g) (N, compression positive, untared; :mod:`loadcomp.processing.sides`), and the
accelerometer along the tool axis reads the same specific force f = a + g (mm/s², up positive).
So, with no instrument besides the cell's own:

- **axis**: the unit vector of the mean reading over the stationary stretch before the test
  (the tool at rest: f = g along the vertical), its uncertainty the angle the readings' scatter
  allows (standard error of the direction), and the tilt from the sensor's z;
- **bias**: the reading's magnitude at rest against the local gravity ``g_m_s2`` (the
  configuration's, e.g. from the lab's gravity map), mm/s², with its standard error;
- **delay**: the lag D of the accelerometer behind the force on the common timeline (negative:
  ahead of it; the load cell's own residual lag counts here too), the peak of
  the cross-correlation of f(t) with −F_cal(t) over the moving part (both on a 1 ms grid,
  sub-millisecond by a parabola through the peak), its uncertainty the spread of D over the
  run's halves, and the residual RMS of f(t + D) − k·(−F_cal(t)) (k fitted: m·10⁻³).

Each figure carries its provenance (which recording, which samples, the fit's residual). No
simulator is read (:mod:`loadcomp.processing` and the recording only).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from loadcomp.processing.accel import G_STANDARD_MM_S2, AccelFront, accel_spec
from loadcomp.processing.front import ForceFront
from loadcomp.processing.offline import NodeInputs
from loadcomp.processing.settings import NodeSettings

FloatArray = NDArray[np.float64]
GRID_NS = 1_000_000
MAX_LAG_MS = 40


@dataclass(frozen=True)
class AccelCalibration:
    """The accelerometer's identified figures (module docstring); angles deg, mm/s², ms."""

    axis: tuple[float, float, float]
    tilt_deg: float
    u_tilt_deg: float
    bias_mm_s2: float
    u_bias_mm_s2: float
    delay_ms: float
    u_delay_ms: float
    residual_mm_s2: float
    provenance: dict[str, Any] = field(default_factory=dict)

    def describe(self) -> dict[str, Any]:
        return asdict(self)


def _stationary(inputs: NodeInputs, t_acc: NDArray[np.int64], rest_s: float) -> NDArray[np.bool_]:
    """Readings before the first running test state (less 0.2 s), else the first ``rest_s``."""
    start = next((s.recv_time_ns for s in inputs.states if s.running), None)
    if start is None:
        return t_acc < t_acc[0] + round(rest_s * 1e9)
    return t_acc < start - 200_000_000


def _xcorr_lag_ms(f: FloatArray, g: FloatArray) -> float:
    """Lag (grid steps, sub-step) maximising Σ f(t + D)·g(t)."""
    f = f - f.mean()
    g = g - g.mean()
    lags = list(range(-MAX_LAG_MS, MAX_LAG_MS + 1))
    n = len(f)
    c = np.array([float(np.dot(f[max(0, k):n + min(0, k)], g[max(0, -k):n - max(0, k)]))
                  for k in lags])
    i = int(np.argmax(c))
    best = float(lags[i])
    if 0 < i < len(c) - 1:
        den = c[i - 1] - 2 * c[i] + c[i + 1]
        if den < 0:
            best += 0.5 * (c[i - 1] - c[i + 1]) / den
    return float(best * GRID_NS / 1e6)


def identify_accel(inputs: NodeInputs, st: NodeSettings, *, g_m_s2: float = 9.80665,
                   source: str = "", rest_s: float = 1.0) -> AccelCalibration:
    """Axis, bias and delay of the accelerometer from a free-air run (module docstring).
    ``st``: the load cell's calibration (gain, de-filter); ``source``: the recording's name."""
    acc = inputs.accel
    if acc is None or len(acc) < 200:
        raise ValueError(f"{source or 'the run'}: no accelerometer readings to calibrate from "
                         "(record ref/accel: services.accel_ingest)")
    if len(inputs.wrench) < 1000:
        raise ValueError(f"{source or 'the run'}: too few load-cell samples")
    raw = AccelFront(accel_spec(align=st.align_clocks, block_s=st.clock_block_s,
                                window_blocks=st.clock_window_blocks))
    t_a, _, _ = raw(acc)
    rest = _stationary(inputs, t_a, rest_s)
    if rest.sum() < 20:
        raise ValueError(f"{source or 'the run'}: under 20 accelerometer readings at rest before "
                         "the test")
    g_rest = acc.g_xyz[rest]
    mean = g_rest.mean(axis=0)
    norm = float(np.linalg.norm(mean))
    axis = mean / norm
    spread = g_rest - mean
    perp = spread - np.outer(spread @ axis, axis)
    u_tilt = math.degrees(float(np.sqrt(np.mean(np.sum(perp ** 2, axis=1)))) / norm
                          / math.sqrt(len(g_rest)))
    tilt = math.degrees(math.acos(max(-1.0, min(1.0, float(axis[2])))))
    along = g_rest @ axis * G_STANDARD_MM_S2
    bias = float(along.mean()) - g_m_s2 * 1000.0
    u_bias = float(along.std(ddof=1)) / math.sqrt(len(along))
    # the delay: accelerometer (on the identified axis) against the load cell, moving part
    t_a, _, f_a = AccelFront(raw.timeline.spec, tuple(axis.tolist()))(acc)
    t_f, f_cal, _ = ForceFront(st)(inputs.wrench)
    lo = max(int(t_a[~rest][0]) if (~rest).any() else int(t_a[0]), int(t_f[0]))
    hi = min(int(t_a[-1]), int(t_f[-1]))
    if hi - lo < 2_000_000_000:
        raise ValueError(f"{source or 'the run'}: under 2 s of moving free-air data")
    grid = np.arange(lo, hi, GRID_NS)
    fa = np.interp(grid, t_a, f_a)
    ff = np.interp(grid, t_f, -f_cal)
    d_ms = _xcorr_lag_ms(fa, ff)
    half = len(grid) // 2
    halves = [_xcorr_lag_ms(fa[:half], ff[:half]), _xcorr_lag_ms(fa[half:], ff[half:])]
    shifted = np.interp(grid + round(d_ms * 1e6), t_a, f_a)
    k = float(np.dot(shifted, ff) / np.dot(ff, ff))
    resid = float(np.sqrt(np.mean((shifted - k * ff) ** 2)))
    return AccelCalibration(
        (float(axis[0]), float(axis[1]), float(axis[2])), tilt, u_tilt, bias, u_bias, d_ms,
        abs(halves[0] - halves[1]) / 2, resid,
        {"recording": source, "rest_readings": int(rest.sum()),
         "moving_s": (hi - lo) / 1e9, "fit": "cross-correlation with -F_cal, 1 ms grid",
         "delay_halves_ms": halves, "mass_kg": 1000.0 / k if k else math.nan})


__all__ = ["AccelCalibration", "identify_accel"]
