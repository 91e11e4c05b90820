"""The ATI load cell behind a Net F/T box, sampled on the box's own 7 kHz clock.

Force at the sensing plane (Fz, compression positive, N): the tool of mass m hangs below it, so
F_s = F_obj − m·(g + a) (F_obj the test object's force on the tool, a the tool's acceleration,
up positive; free air at rest: −m·g).

The gauges (per force axis) respond to a load change at once with the immediate gain
G_i = (1 + gain_error)/(1 − ρ₁ − ρ₂), then lose the fractions ρ₁ (time constant τ₁: the
settling §6.2.4 saw, 3 N after a rapid change against a spring) and ρ₂ (τ₂: slow creep)::

    gauge = G_i·(F_s − R₁ − R₂),   τ_k·Ṙ_k = ρ_k·F_s − R_k   (per internal sample, exact for a
                                                             held input)

so a settled static load reads (1 + gain_error)·F_s (Tables 5.1/5.2) and a fast one up to
G_i·F_s. The box samples the gauges at its internal clock, 7000·(1 + ``ft_clock_error``) Hz of
true time; ``ft_sequence`` counts those samples from the sim epoch. Per internal sample: gauge
saturation (|gauge| above the full scale: clipped, status bit), gauge noise, then the box's
low-pass — ``ft_filter_stages`` cascaded first-order sections at 7 kHz whose cascade is −3 dB at
the ``setuserfilter`` cutoff (the compensator is told only the setting). Every n-th internal
sample (n = round(7000/rate)) becomes an RDT record, with output noise added and rounded to
counts; it leaves the box ``ft_latency_s`` later. Raw counts are (Fx, Fy, fz_raw_sign·Fz)·cpf
and (Tx, Ty, Tz)·cpt. All recursions run as banded triangular solves (LAPACK ``dtbtrs``) over
blocks, carrying their state from block to block: the same bits in any block split.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from loadcomp.sim.clocks import Oscillator
from loadcomp.sim.params import G_M_S2, NETFT_FILTER_CUTOFF_HZ, CellParams
from loadcomp.sim.trajectory import Trajectory

FloatArray = NDArray[np.float64]

FT_CLOCK_HZ = 7000
"""The box's internal sample clock (nominal), Hz."""
STATUS_ERROR = 0x80000000
"""Net F/T status word: error summary bit."""
STATUS_SATURATION = 0x00020000
"""Net F/T status word: gauge saturation bit."""
STATUS_SATURATED = STATUS_ERROR | STATUS_SATURATION


def decimation(rate_hz: float) -> int:
    """Internal samples per RDT record for a requested rate (the box's 7000/n)."""
    if not 0 < rate_hz <= FT_CLOCK_HZ:
        raise ValueError(f"rate_hz must be in (0, 7000], got {rate_hz}")
    return max(1, round(FT_CLOCK_HZ / rate_hz))


def stage_alpha(index: int, stages: int) -> float | None:
    """Smoothing factor of each first-order section at 7 kHz for filter ``index`` (None: off)."""
    fc = NETFT_FILTER_CUTOFF_HZ[index]
    if fc is None:
        return None
    f_stage = fc / math.sqrt(2.0 ** (1.0 / stages) - 1.0)  # the cascade is −3 dB at fc
    return 1.0 - math.exp(-2.0 * math.pi * f_stage / FT_CLOCK_HZ)


def first_order(x: FloatArray, alpha: float, prev: FloatArray) -> FloatArray:
    """y_m = y_{m−1} + α·(x_m − y_{m−1}) down the rows of ``x`` (n×k) from y_{−1} = ``prev``."""
    from scipy.linalg.lapack import dtbtrs

    n = x.shape[0]
    rhs = alpha * x
    rhs[0] += (1.0 - alpha) * prev
    ab = np.empty((2, n))
    ab[0] = 1.0
    ab[1] = -(1.0 - alpha)
    y, info = dtbtrs(ab, rhs, uplo="L", diag="U")
    if info != 0:
        raise RuntimeError(f"dtbtrs failed ({info})")
    return np.asarray(y)


class NetFtBox:
    """Stateful block processor of one RDT stream (records in order; module docstring)."""

    def __init__(self, p: CellParams, traj: Trajectory, rate_hz: float) -> None:
        self.p = p
        self.traj = traj
        self.div = decimation(rate_hz)
        self.clock = Oscillator(p.ft_clock_error)
        self.tick_s = 1.0 / FT_CLOCK_HZ
        self.gain_i = traj.gain_immediate
        self.rho = (p.ft_relax_fraction, p.ft_creep_fraction)
        self.beta = tuple(1.0 - math.exp(-self.tick_s / tau)
                          for tau in (p.ft_relax_time_s, p.ft_creep_time_s))
        self.alpha = stage_alpha(p.ft_filter_index, p.ft_filter_stages)
        self.stages = p.ft_filter_stages
        self._fs = np.array([p.ft_full_scale_n] * 3 + [p.ft_full_scale_torque_nm] * 3)
        sign = np.array([1.0, 1.0, float(p.fz_raw_sign), 1.0, 1.0, 1.0])
        self._scale = sign * np.array([p.counts_per_force] * 3 + [p.counts_per_torque] * 3)
        self._sig_pre = np.array([p.ft_noise_xy_n, p.ft_noise_xy_n, p.ft_noise_n]
                                 + [p.ft_noise_torque_nm] * 3)
        self._sig_post = np.array([p.ft_noise_post_n * p.ft_noise_xy_n / max(p.ft_noise_n, 1e-12)]
                                  * 2 + [p.ft_noise_post_n] + [0.0] * 3)
        self._next_tick = 0
        self._relax: FloatArray | None = None
        self._filt: list[FloatArray] | None = None

    def tick_true_s(self, m: NDArray[np.int64]) -> FloatArray:
        """True time of internal samples m (s)."""
        return self.clock.true(m * self.tick_s)

    def sensing_plane(self, m: NDArray[np.int64]) -> FloatArray:
        """Noise-free forces at the sensing plane at internal samples m: n×6 (Fz compression
        positive, N; the other axes carry no load here)."""
        s = self.traj.sample(self.tick_true_s(m))
        out = np.zeros((len(m), 6))
        out[:, 2] = s.f_obj - self.p.tool_mass_kg * (G_M_S2 + s.a_tool * 1e-3)
        return out

    def process(self, j0: int, n: int, pre: FloatArray, post: FloatArray
                ) -> tuple[NDArray[np.int64], NDArray[np.int64], FloatArray]:
        """Records j0 … j0 + n − 1 (after the previous call's): counts (n×6), status (n), the
        filtered readings (n×6: N, N, N compression positive, N·m). ``pre``: standard normal
        draws per internal sample ((j0 + n)·div − first tick) × 6, ``post``: n × 6."""
        m_end = (j0 + n - 1) * self.div  # the last record's internal sample
        m = np.arange(self._next_tick, m_end + 1, dtype=np.int64)
        if pre.shape[0] != len(m):
            raise ValueError("records must be processed in order, each once")
        fs = self.sensing_plane(m)
        if self._relax is None:  # powered long before the epoch, at rest: settled
            self._relax = np.array([r * fs[0] for r in self.rho])
            self._filt = None
        relax = np.empty((2,) + fs.shape)
        for k in range(2):
            relax[k] = first_order(self.rho[k] * fs, self.beta[k], self._relax[k])
        self._relax = relax[:, -1].copy()
        gauge = self.gain_i * (fs - relax[0] - relax[1])
        over = np.abs(gauge) > self._fs
        clean = np.clip(gauge, -self._fs, self._fs)
        x = clean + pre * self._sig_pre
        if self.alpha is not None:
            if self._filt is None:  # settled on the (noise-free) rest reading
                self._filt = [clean[0].copy() for _ in range(self.stages)]
            for k in range(self.stages):
                x = first_order(x, self.alpha, self._filt[k])
                self._filt[k] = x[-1].copy()
        pick = (np.arange(j0, j0 + n, dtype=np.int64) * self.div) - self._next_tick
        self._next_tick = m_end + 1
        y = x[pick] + post * self._sig_post
        over_rec = np.zeros(n, dtype=bool)
        hit = np.flatnonzero(over.any(axis=1))
        if len(hit):  # a record flags saturation of any internal sample since the previous one
            rec = np.minimum(np.searchsorted(pick, hit, side="left"), n - 1)
            over_rec[rec] = True
        counts = np.rint(y * self._scale).astype(np.int64)
        status = np.where(over_rec, STATUS_SATURATED, 0).astype(np.int64)
        return counts, status, y

    def ticks_needed(self, j0: int, n: int) -> int:
        """Internal samples :meth:`process` consumes for records j0 … j0 + n − 1."""
        return (j0 + n - 1) * self.div + 1 - self._next_tick

    def record_time_s(self, j: NDArray[np.int64]) -> FloatArray:
        """True time of records j (their internal sample), s."""
        return self.tick_true_s(j * self.div)
