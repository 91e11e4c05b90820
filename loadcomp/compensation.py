"""Inertial compensation of the load-cell force: ``F_comp = F_mes + a_est · m_tool``.

Signs and units: forces in N, compression positive; acceleration up positive, mm/s² on the bus
(converted to m/s² here); the tool mass in kg. The load cell reads ``F = F_contact − m·(g + a)``, so
at rest in free air ``F_rest = −m·g`` and

    m_tool = −F_rest / g,     F_mes = F − F_rest = F_contact − m·a,     F_comp = F_mes + m·a_est.

Pairing by timestamps only (replay reproduces it exactly): an estimator with lag ``delay`` publishes at
pose time τ the acceleration of τ − delay, so the force sample at time t is compensated with the
estimates interpolated at τ = t + delay. A sample is released as soon as an estimate with τ ≥ t + delay
exists; if none has come once a force sample ``bound`` later has arrived, it is released with the newest
estimate and flagged ``late``. Samples still waiting at the end of a stream are not released.

The tool mass is tared when the test starts (``running`` rises at time t0) from the force samples in
``[t0 − margin − window, t0 − margin)``: the robot is still at rest in free air then, never pressing the
preload. A window whose standard deviation exceeds the limit is refused (no compensation, diag event).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

from loadcomp.proto import loadcomp_pb2 as pb


@dataclass(frozen=True, slots=True)
class TareResult:
    t_ns: int  # applies to force samples from this time on
    f_rest_n: float
    std_n: float
    samples: int
    m_tool_kg: float
    ok: bool
    reason: str = ""


class Tare:
    """Keeps the recent force readings and tares the tool mass from a window before the test start."""

    def __init__(self, window_ns: int, margin_ns: int, max_std_n: float, g_m_s2: float) -> None:
        self.window_ns = window_ns
        self.margin_ns = margin_ns
        self.max_std_n = max_std_n
        self.g = g_m_s2
        self._hist: deque[tuple[int, float]] = deque()

    def add(self, t_ns: int, f_n: float) -> None:
        self._hist.append((t_ns, f_n))
        horizon = t_ns - 2 * (self.window_ns + self.margin_ns)
        while self._hist and self._hist[0][0] < horizon:
            self._hist.popleft()

    def take(self, t0_ns: int) -> TareResult:
        end = t0_ns - self.margin_ns
        vals = [f for t, f in self._hist if end - self.window_ns <= t < end]
        if len(vals) < 10:
            return TareResult(t0_ns, 0.0, 0.0, len(vals), 0.0, False, "too few samples before start")
        mean = math.fsum(vals) / len(vals)
        std = math.sqrt(math.fsum((v - mean) ** 2 for v in vals) / (len(vals) - 1))
        m = -mean / self.g
        if std > self.max_std_n:
            return TareResult(t0_ns, mean, std, len(vals), m, False,
                              f"window not stationary: std {std:.2f} N > {self.max_std_n:.2f} N")
        if m <= 0:
            return TareResult(t0_ns, mean, std, len(vals), m, False,
                              f"rest reading {mean:.2f} N implies a non-positive tool mass")
        return TareResult(t0_ns, mean, std, len(vals), m, True)


@dataclass(slots=True)
class _Pending:
    """A force sample waiting for its estimate (values copied: callers may reuse messages)."""

    seq: int
    source_time_ns: int
    t_ns: int
    f_cal_n: float


@dataclass
class DelayMatcher:
    """Pairs force samples with one estimator's estimates (see module docstring)."""

    estimator: str
    delay_ns: int
    bound_ns: int
    _est: deque[tuple[int, float]] = field(default_factory=deque)  # (τ, a_mm_s2)
    _pending: deque[_Pending] = field(default_factory=deque)
    late: int = 0

    def add_estimate(self, tau_ns: int, a_mm_s2: float) -> None:
        if self._est and tau_ns <= self._est[-1][0]:
            return  # not newer: ignore (duplicates / reordering upstream)
        self._est.append((tau_ns, a_mm_s2))

    def add_force(self, p: _Pending) -> None:
        self._pending.append(p)

    def ready(self, newest_force_ns: int) -> list[tuple[_Pending, float, bool]]:
        """Release what can be paired now: ``(sample, a_mm_s2 at its time, late)``."""
        out: list[tuple[_Pending, float, bool]] = []
        est = self._est
        while self._pending:
            p = self._pending[0]
            target = p.t_ns + self.delay_ns
            if est and est[-1][0] >= target:
                # drop estimates no longer needed (keep the one just before target)
                while len(est) >= 2 and est[1][0] <= target:
                    est.popleft()
                t0, a0 = est[0]
                if t0 >= target or len(est) == 1:
                    a = a0
                else:
                    t1, a1 = est[1]
                    a = a0 + (a1 - a0) * ((target - t0) / (t1 - t0))
                out.append((p, a, False))
            elif newest_force_ns - p.t_ns > self.bound_ns:
                self.late += 1
                out.append((p, est[-1][1] if est else 0.0, True))
            else:
                break
            self._pending.popleft()
        return out


@dataclass
class Compensator:
    """One compensated stream per estimator; feed messages in arrival (or log-time) order."""

    delays_ns: dict[str, int]
    bound_ns: int = 200_000_000
    tare_window_ns: int = 1_000_000_000
    tare_margin_ns: int = 100_000_000
    tare_max_std_n: float = 1.0
    g_m_s2: float = 9.80665
    gain: float = 1.0
    offset_n: float = 0.0

    def __post_init__(self) -> None:
        self.matchers = {
            name: DelayMatcher(name, d, self.bound_ns) for name, d in self.delays_ns.items()
        }
        self._tare = Tare(self.tare_window_ns, self.tare_margin_ns, self.tare_max_std_n, self.g_m_s2)
        self.tares: list[TareResult] = []
        self._running = False
        self.events: list[str] = []

    @property
    def tare(self) -> TareResult | None:
        return self.tares[-1] if self.tares else None

    def calibrated(self, f_raw_n: float) -> float:
        """Static load-cell calibration: reading → reference scale force."""
        return (f_raw_n - self.offset_n) / self.gain

    def on_test_state(self, msg: pb.TestState) -> None:
        if msg.running and not self._running:
            res = self._tare.take(msg.recv_time_ns)
            self.tares.append(res)
            if res.ok:
                self.events.append(
                    f"tared: m_tool = {res.m_tool_kg:.4f} kg from {res.samples} samples "
                    f"(rest {res.f_rest_n:.3f} N, std {res.std_n:.3f} N)"
                )
            else:
                self.events.append(f"tare refused: {res.reason}; forces are not compensated")
        self._running = msg.running

    def on_estimate(self, msg: pb.Estimate) -> list[pb.Force]:
        m = self.matchers.get(msg.estimator)
        if m is None:
            return []
        m.add_estimate(msg.recv_time_ns, msg.a_mm_s2)
        return self._release(m, None)

    def on_wrench(self, msg: pb.Wrench) -> list[pb.Force]:
        f = self.calibrated(msg.force_n)
        self._tare.add(msg.recv_time_ns, f)
        out: list[pb.Force] = []
        for m in self.matchers.values():
            m.add_force(_Pending(msg.seq, msg.source_time_ns, msg.recv_time_ns, f))
            out.extend(self._release(m, msg.recv_time_ns))
        return out

    def _release(self, m: DelayMatcher, newest_force_ns: int | None) -> list[pb.Force]:
        newest = newest_force_ns if newest_force_ns is not None else -(1 << 62)
        out = []
        for p, a, late in m.ready(newest):
            out.append(self._force(m.estimator, p, a, late))
        return out

    def _tare_for(self, t_ns: int) -> TareResult | None:
        for res in reversed(self.tares):
            if res.t_ns <= t_ns:
                return res
        return None

    def _force(self, name: str, p: _Pending, a_mm_s2: float, late: bool) -> pb.Force:
        tare = self._tare_for(p.t_ns)
        msg = pb.Force(
            estimator=name, seq=p.seq, source_time_ns=p.source_time_ns, recv_time_ns=p.t_ns,
            a_mm_s2=a_mm_s2, late=late,
        )
        if tare is not None and tare.ok:
            f_mes = p.f_cal_n - tare.f_rest_n
            msg.fz_mes_n = f_mes
            msg.fz_comp_n = f_mes + a_mm_s2 * 1e-3 * tare.m_tool_kg
            msg.m_tool_kg = tare.m_tool_kg
            msg.tared = True
        else:
            msg.fz_mes_n = msg.fz_comp_n = p.f_cal_n
        return msg
