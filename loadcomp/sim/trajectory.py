"""The integrated motion of the cell on its fixed grid of true time, and sampling it.

The arm (:mod:`loadcomp.sim.arm`) is integrated on t_k = k·Δt in blocks of ``BLOCK_STEPS``
steps, block b from the end state of block b − 1, on demand and in order; blocks are cached
(least recently used, ``cache_blocks`` of them) and recomputed from their stored start state
when evicted, so every consumer — the EGM stream, the Net F/T, the instruments, offline arrays,
the two simulator processes — sees the same bits. An offline session that fits in the cache is
integrated once; a longer one once per stream that walks it (four).

Overload: when the noise-free gauge reading (before the box's filter) first exceeds the full
scale during the test, the RAPID program halts ``halt_delay_s`` later (:meth:`Controller.halt`);
the block is integrated again with the changed plan (only times after the halt differ).

Sampling at any true times (the devices' own clocks): the tool and link positions by cubic
Hermite interpolation of the grid's positions and speeds, speeds and accelerations linearly;
the object's force from the interpolated position and speed through the same force law.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from loadcomp.sim.arm import DT_S, Arm, ArmState
from loadcomp.sim.controller import Controller
from loadcomp.sim.objects import Spring
from loadcomp.sim.params import G_M_S2, CellParams

FloatArray = NDArray[np.float64]

BLOCK_STEPS = 512
"""Grid steps per integration block (0.256 s; ≈ 2 ms of CPU each)."""
CACHE_BLOCKS = 384
"""Integrated blocks kept in memory by default (≈ 100 s of motion, ≈ 15 MB: 9 float arrays of
BLOCK_STEPS per block)."""
BLOCK_S = BLOCK_STEPS * DT_S
"""True time one block spans, s."""
STREAM_CACHE_S = 8.0
"""Motion kept by a process that streams the cell live (s; 32 blocks, ≈ 1.3 MB): the simulators
and ``accel_ingest``'s simulated source walk the blocks in order and do not read behind the stream
(a block that is read again is recomputed, the same bits). With :data:`CACHE_BLOCKS` each of them
grew by ≈ 15 MB during its first 100 s."""


@dataclass(frozen=True)
class Block:
    """Grid points k0 … k0 + BLOCK_STEPS − 1: positions rel. to the contact zero point (mm),
    speeds (mm/s), accelerations (mm/s²), the object's force on the tool (N)."""

    k0: int
    q: FloatArray
    vq: FloatArray
    z1: FloatArray
    v1: FloatArray
    z2: FloatArray
    v2: FloatArray
    a1: FloatArray
    a2: FloatArray
    f_obj: FloatArray


@dataclass(frozen=True)
class Sampled:
    """The motion at arbitrary true times (absolute z, mm; mm/s; mm/s²; N)."""

    t_s: FloatArray
    z_tool: FloatArray
    v_tool: FloatArray
    a_tool: FloatArray
    z_link: FloatArray
    z_motor: FloatArray
    v_motor: FloatArray
    f_obj: FloatArray


class Trajectory:
    """Block-wise integrated motion of one session (module docstring)."""

    def __init__(self, p: CellParams, ctrl: Controller, spring: Spring | None, *,
                 cache_blocks: int = CACHE_BLOCKS) -> None:
        if cache_blocks < 1:
            raise ValueError(f"cache_blocks must be >= 1, got {cache_blocks}")
        self.p = p
        self.cache_blocks = int(cache_blocks)
        self.ctrl = ctrl
        self.spring = spring
        self.arm = Arm(p, spring)
        self.dt = DT_S
        self.z0 = p.contact_zero_z_mm
        q0 = float(ctrl.motor(np.array([0.0]))[0][0]) - self.z0
        self._starts: list[ArmState] = [self.arm.rest_state(q0)]
        self._cache: OrderedDict[int, Block] = OrderedDict()
        rho = p.ft_relax_fraction + p.ft_creep_fraction
        self.gain_immediate = (1.0 + p.ft_gain_error) / (1.0 - rho)
        """Reading per N of a fast load change (before the gauges relax)."""

    # ------------------------------------------------------------------ blocks
    def block(self, b: int) -> Block:
        """Block ``b`` (integrating every earlier block first if needed)."""
        blk = self._cache.get(b)
        if blk is not None:
            self._cache.move_to_end(b)
            return blk
        while len(self._starts) <= b:  # the start of b needs every block before it
            self._compute(len(self._starts) - 1)
        return self._compute(b)

    def _compute(self, b: int) -> Block:
        blk, end = self._integrate(b)
        if self._overload(blk):
            blk, end = self._integrate(b)  # the halted plan; earlier times are unchanged
        if len(self._starts) == b + 1:
            self._starts.append(end)
        self._cache[b] = blk
        if len(self._cache) > self.cache_blocks:
            self._cache.popitem(last=False)
        return blk

    def _integrate(self, b: int) -> tuple[Block, ArmState]:
        k0 = b * BLOCK_STEPS
        t = (k0 + np.arange(BLOCK_STEPS + 1, dtype=np.float64)) * self.dt
        q, vq, _ = self.ctrl.motor(t)
        q = q - self.z0
        res = self.arm.integrate(self._starts[b], q, vq)
        a1, a2 = self.arm.accelerations(res, q[:-1], vq[:-1])
        y = res.y
        return Block(k0, q[:-1], vq[:-1], y[:, 0], y[:, 1], y[:, 2], y[:, 3], a1, a2,
                     res.f_obj), res.end

    def _overload(self, blk: Block) -> bool:
        """Halt the controller at the block's first overload during the test (once)."""
        c, p = self.ctrl, self.p
        if c.halted_at_s is not None or self.spring is None:
            return False
        g = self.gain_immediate * (blk.f_obj - p.tool_mass_kg * (G_M_S2 + blk.a2 * 1e-3))
        over = np.flatnonzero(np.abs(g) > p.ft_full_scale_n)
        if not len(over):
            return False
        t = (blk.k0 + over) * self.dt
        tc = c.clock.device(t)
        ok = np.flatnonzero((tc >= c.t_running_on_s) & (tc < c.t_running_off_s))
        if not len(ok):
            return False
        c.halt(float(tc[ok[0]]) + p.halt_delay_s)
        return True

    def integrate_until(self, t_s: float) -> None:
        """Integrate every block up to true time ``t_s`` (e.g. to find a halt)."""
        last = int(math.floor(t_s / self.dt)) // BLOCK_STEPS
        for b in range(last + 1):
            self.block(b)

    # ------------------------------------------------------------------ sampling
    def sample(self, t_s: FloatArray) -> Sampled:
        """The motion at true times ``t_s`` (s ≥ 0; module docstring)."""
        t = np.asarray(t_s, dtype=np.float64)
        x = t / self.dt
        k = np.floor(x).astype(np.int64)
        f = x - k
        lo = int(k.min()) // BLOCK_STEPS if len(k) else 0
        hi = (int(k.max()) + 1) // BLOCK_STEPS if len(k) else 0
        blocks = [self.block(b) for b in range(lo, hi + 1)]

        def cat(name: str) -> FloatArray:
            return np.concatenate([getattr(bl, name) for bl in blocks])

        i = k - lo * BLOCK_STEPS
        h = self.dt
        f2, f3 = f * f, f * f * f
        h00, h10, h01, h11 = 2 * f3 - 3 * f2 + 1, f3 - 2 * f2 + f, -2 * f3 + 3 * f2, f3 - f2

        def herm(zn: str, vn: str) -> FloatArray:
            z, v = cat(zn), cat(vn)
            return h00 * z[i] + h10 * h * v[i] + h01 * z[i + 1] + h11 * h * v[i + 1]

        def lin(name: str) -> FloatArray:
            a = cat(name)
            return a[i] + f * (a[i + 1] - a[i])

        z2 = herm("z2", "v2")
        v2 = lin("v2")
        qm, vm, _ = self.ctrl.motor(t)
        return Sampled(t, z2 + self.z0, v2, lin("a2"), herm("z1", "v1") + self.z0, qm, vm,
                       self.object_force(z2, v2))

    def object_force(self, z2: FloatArray, v2: FloatArray) -> FloatArray:
        """Force of the test object on the tool at tool positions rel. to the contact zero (mm)
        and speeds (mm/s): the spring and its guide's friction (the ODE's force law), N."""
        sp = self.spring
        if sp is None:
            return np.zeros_like(z2)
        fs = sp.force_u(sp.zero_offset_mm - z2)[0]
        c = self.arm.c
        return fs * (1.0 - c.mu_tip * np.tanh(v2 / c.v_s))
