"""The tare: the tool's weight and mass from a stationary free-air window before each test.

At rest in free air F_cal = −m·g, so from the window [t0 − margin − W, t0 − margin) before the
test start t0 (the RAPID running flag rose; pose z range and force spread checked, never with the
preload on; the spread is that of 20 ms means, since inverting the box's filter multiplies its
output noise by up to 1/(1 − β) ≈ 140 at 7 kHz and a sample spread would then refuse every
tare)::

    F_rest = mean(F_cal),  m_tool = −F_rest / g,  F_mes = F_cal − F_rest = F_contact − m·a

It applies to samples from t0 + state_wait on (the test-state message may arrive that much after
the forces, and the robot is still at rest then), so the result depends on timestamps only. Times
are integer ns on the common timeline, forces N (compression positive), z mm.

The study's tare (``mode="contact-dwell"``, an ablation and the thesis method): the last 0.2 s at
rest at the contact zero point before the first compression after t0 — with the preload on, the
study's known flaw (§6.1.10). It resolves once that first compression has been seen.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from loadcomp.processing.arrays import Columns
from loadcomp.processing.peaks import CycleDetector

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True, slots=True)
class TareSettings:
    window_ns: int = 1_000_000_000
    margin_ns: int = 100_000_000
    apply_after_ns: int = 100_000_000  # state_wait
    max_std_n: float = 1.0  # of the spread_block_ns means
    spread_block_ns: int = 20_000_000
    max_motion_mm: float = 0.05
    g_m_s2: float = 9.80665
    expected_mass_kg: float | None = None
    mass_tolerance_kg: float = 0.5
    min_samples: int = 10
    check_motion: bool = True  # False: no pose stream (force stationarity only)


@dataclass(frozen=True, slots=True)
class TareResult:
    t0_ns: int  # test start (running rose), host ns
    t_apply_ns: int  # applies to samples from this time on
    f_rest_n: float
    std_n: float
    samples: int
    motion_mm: float
    m_tool_kg: float
    ok: bool
    reason: str = ""

    def describe(self) -> str:
        if self.ok:
            return (f"tared: m_tool = {self.m_tool_kg:.4f} kg from {self.samples} samples "
                    f"(rest {self.f_rest_n:.3f} N, std {self.std_n:.3f} N, pose range "
                    f"{self.motion_mm:.4f} mm)")
        return f"tare refused: {self.reason}; forces are not compensated"


def evaluate_tare(t0_ns: int, forces: Sequence[float], poses_z: Sequence[float],
                  st: TareSettings, block: int = 1) -> TareResult:
    """Tare from the window's calibrated forces and pose z (module docstring); the spread is
    that of the means of ``block`` successive forces. Exactly rounded sums (``math.fsum``): the
    result depends on the values only, not on their grouping."""
    t_apply = t0_ns + st.apply_after_ns
    n = len(forces)
    motion = (max(poses_z) - min(poses_z)) if len(poses_z) else math.inf
    if not st.check_motion:
        motion = 0.0
    if n < st.min_samples or (st.check_motion and len(poses_z) < 2):
        return TareResult(t0_ns, t_apply, 0.0, 0.0, n, motion, 0.0, False,
                          f"too few samples before the start ({n} forces, {len(poses_z)} poses)")
    vals = [float(v) for v in forces]
    mean = math.fsum(vals) / n
    block = max(1, min(block, n // 2))
    means = [math.fsum(vals[i:i + block]) / block for i in range(0, n - block + 1, block)]
    std = math.sqrt(math.fsum((v - mean) ** 2 for v in means) / (len(means) - 1))
    m = -mean / st.g_m_s2

    def bad(reason: str) -> TareResult:
        return TareResult(t0_ns, t_apply, mean, std, n, motion, m, False, reason)

    if std > st.max_std_n:
        return bad(f"window not stationary: force std {std:.2f} N > {st.max_std_n:.2f} N")
    if motion > st.max_motion_mm:
        return bad(f"window not stationary: pose moved {motion:.3f} mm > {st.max_motion_mm} mm")
    if m <= 0:
        return bad(f"rest reading {mean:.2f} N implies a non-positive tool mass")
    if st.expected_mass_kg is not None and abs(m - st.expected_mass_kg) > st.mass_tolerance_kg:
        return bad(f"tared mass {m:.3f} kg is not {st.expected_mass_kg:g} ± "
                   f"{st.mass_tolerance_kg:g} kg (in contact? tool changed?)")
    return TareResult(t0_ns, t_apply, mean, std, n, motion, m, True)


DWELL_NS = 200_000_000
"""The study's tare window at the contact zero point, ns."""
DWELL_BAND_MM = 0.02
"""A pose within this of the contact zero point is at rest there, mm."""
DWELL_TIMEOUT_NS = 20_000_000_000
"""A contact-dwell tare with no compression this long after the start is refused, ns."""


class _DwellSearch:
    """The first compression after a test start, for the study's tare (module docstring)."""

    def __init__(self, t0: int, hysteresis_mm: float, close_ns: int) -> None:
        self.t0 = t0
        self.det = CycleDetector(hysteresis_mm, close_ns)
        self.end: int | None = None
        self.failed = ""

    def feed(self, t: IntArray, z: FloatArray, zbuf: Columns) -> None:
        if self.end is not None or self.failed:
            return
        for ti, zi in zip(t.tolist(), z.tolist(), strict=True):
            if ti <= self.t0:
                continue
            c = self.det.update(ti, zi)
            if c is not None and c.t_bottom > self.t0:
                zt, zz = zbuf.col("t"), zbuf.col("v")
                sel = np.flatnonzero((zt >= c.t_top0) & (zt <= c.t_bottom)
                                     & (np.abs(zz - c.z_ref) < DWELL_BAND_MM))
                if len(sel) < 10:
                    self.failed = "no rest at the contact zero point before the first compression"
                else:
                    self.end = int(zt[sel[-1]])
                return
            if ti > self.t0 + DWELL_TIMEOUT_NS:
                self.failed = "no compression after the test start to tare at"
                return


class TareKeeper:
    """Tare bookkeeping over chunks of forces and poses (module docstring).

    Keeps the recent (t, F_cal) and (t, z); a test start queues a request that is resolved once
    both streams have passed the window end (so the result depends on timestamps only).
    ``cycles``: (hysteresis mm, close-after ns) of the cycle detection, for ``contact-dwell``.
    """

    def __init__(self, st: TareSettings, *, mode: str = "before-start",
                 cycles: tuple[float, int] = (5.0, 300_000_000)) -> None:
        self.st = st
        self.mode = mode
        self._cycles = cycles
        self._dwell: _DwellSearch | None = None
        self._f = Columns({"t": np.int64, "v": np.float64})
        self._z = Columns({"t": np.int64, "v": np.float64})
        self._pending: list[int] = []
        self.results: list[TareResult] = []
        self._apply = np.zeros(0, dtype=np.int64)
        self.events: list[str] = []
        self._events_taken = 0
        self._running = False
        self.late_states = 0
        self._keep = st.window_ns + st.margin_ns + 2 * st.apply_after_ns + 1_000_000_000
        if mode == "contact-dwell":
            self._keep = DWELL_TIMEOUT_NS + 2_000_000_000

    def new_events(self) -> list[str]:
        """The events added since the previous call (the services log each one once)."""
        new = self.events[self._events_taken:]
        self._events_taken = len(self.events)
        return new

    def add_forces(self, t: IntArray, f: FloatArray) -> None:
        self._add(self._f, t, f)

    def add_poses(self, t: IntArray, z: FloatArray) -> None:
        if self._dwell is not None and len(t):
            self._z.append({"t": t, "v": z})
            self._dwell.feed(t, z, self._z)
            self._resolve()
            return
        self._add(self._z, t, z)

    def _add(self, buf: Columns, t: IntArray, v: FloatArray) -> None:
        if len(t) == 0:
            return
        buf.append({"t": t, "v": v})
        self._resolve()
        tb = buf.col("t")
        buf.drop_front(int(np.searchsorted(tb, int(tb[-1]) - self._keep, side="left")))

    def on_running(self, t_ns: int, running: bool, horizon_ns: int) -> None:
        """The test state at host time ``t_ns``; ``horizon_ns``: newest force/pose time seen."""
        if running and not self._running:
            if horizon_ns >= t_ns + self.st.apply_after_ns:
                self.late_states += 1
                self.events.append("test-state message came later than state_wait: the tare "
                                   "switch-over point depends on arrival order")
            self._pending.append(t_ns)
            if self.mode == "contact-dwell" and self._dwell is None:
                self._dwell = _DwellSearch(t_ns, *self._cycles)
            self._resolve()
        self._running = running

    def _last(self, buf: Columns) -> int:
        return int(buf.last("t")) if len(buf) else -(1 << 62)

    def _resolve(self) -> None:
        if self.mode == "contact-dwell":
            self._resolve_dwell()
            return
        while self._pending:
            t0 = self._pending[0]
            end = t0 - self.st.margin_ns
            if self._last(self._f) < end or (self.st.check_motion and self._last(self._z) < end):
                return
            start = end - self.st.window_ns
            fs = _window(self._f, start, end)
            zs = _window(self._z, start, end)
            self._push(evaluate_tare(t0, fs.tolist(), zs.tolist(), self.st,
                                     self._block(len(fs), self.st.window_ns)))
            self._pending.pop(0)

    def _resolve_dwell(self) -> None:
        d = self._dwell
        if d is None or not self._pending:
            return
        t0 = self._pending[0]
        if d.failed:
            res = TareResult(t0, t0 + self.st.apply_after_ns, 0.0, 0.0, 0, 0.0, 0.0, False,
                             d.failed)
        elif d.end is not None and self._last(self._f) >= d.end:
            fs = _window(self._f, d.end - DWELL_NS, d.end)
            zs = _window(self._z, d.end - DWELL_NS, d.end)
            res = evaluate_tare(t0, fs.tolist(), zs.tolist(), self.st,
                                self._block(len(fs), DWELL_NS))
        else:
            return
        self._push(res)
        self._pending.pop(0)
        self._dwell = _DwellSearch(self._pending[0], *self._cycles) if self._pending else None
        tb = self._z.col("t")
        if len(tb):
            self._z.drop_front(int(np.searchsorted(tb, int(tb[-1]) - self._keep, "left")))

    def _block(self, n: int, window_ns: int) -> int:
        """Forces per spread block for ``n`` forces over ``window_ns``."""
        return max(1, round(n * self.st.spread_block_ns / window_ns))

    def _push(self, res: TareResult) -> None:
        self.results.append(res)
        self._apply = np.array([r.t_apply_ns for r in self.results], dtype=np.int64)
        self.events.append(res.describe())

    def pending_from(self) -> int | None:
        """Earliest time a tare still unresolved will apply from (None: none pending)."""
        return self._pending[0] + self.st.apply_after_ns if self._pending else None

    def index(self, t: IntArray) -> IntArray:
        """Index into :attr:`results` of the tare in force at each t (−1: none)."""
        return np.searchsorted(self._apply, t, side="right") - 1

    def at(self, t_ns: int) -> TareResult | None:
        """The tare in force at ``t_ns`` (the newest with t_apply ≤ t), or None."""
        i = int(self.index(np.array([t_ns]))[0])
        return self.results[i] if i >= 0 else None

    def columns(self, t: IntArray) -> tuple[NDArray[np.bool_], FloatArray, FloatArray]:
        """Per time: (a valid tare is in force, its F_rest N, its m_tool kg)."""
        ti = self.index(t)
        ok = np.array([r.ok for r in self.results] + [False])
        rest = np.array([r.f_rest_n for r in self.results] + [0.0])
        mass = np.array([r.m_tool_kg for r in self.results] + [0.0])
        return ok[ti], rest[ti], mass[ti]


def _window(buf: Columns, start: int, end: int) -> FloatArray:
    t = buf.col("t")
    a = int(np.searchsorted(t, start, side="left"))
    b = int(np.searchsorted(t, end, side="left"))
    return buf.col("v")[a:b]


__all__ = ["TareKeeper", "TareResult", "TareSettings", "evaluate_tare"]
