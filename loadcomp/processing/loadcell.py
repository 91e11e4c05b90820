"""The load-cell reading made a force on the reference scale: filter inversion, gain, offset.

Reading model (what the Net F/T reports on the compression axis, N; compression positive)::

    y = LPF( G·(F_contact − m·(g + a)) + b ) + noise           G: static gain, b: offset

The box's low-pass (``setuserfilter``) is modelled as ``stages`` identical first-order sections,
the cascade −3 dB at the cutoff f_c (each section at f_s = f_c/√(2^{1/N} − 1); N = 1: f_s = f_c;
the structure and cutoff come from the cell's identification,
:func:`loadcomp.calibration.identify.loadcell_filter`), inverted section by section, sample by
sample. The time between two records comes from the box's own clock, ``ft_sequence`` (7 kHz
ticks), so each inversion is exact whatever the RDT rate and across lost records for an input held
over the step (y_j = β_j·y_{j−1} + (1 − β_j)·x_j)::

    β_j = exp(−2π·f_s·Δt_j),   Δt_j = (ft_sequence_j − ft_sequence_{j−1}) / 7000 Hz
    x_j = (y_j − β_j·y_{j−1}) / (1 − β_j)
    F_cal = (x − b) / G

Each inverted section multiplies the noise at high frequency by ≈ 2/(2π·f_s·Δt) (≈ 25 for a
12 Hz section at 1 kHz): with more than one section the inversion is regularised — every
inverted section is followed by a first-order section at ``regularise_hz`` (same recursion,
forward), so the net response is that faster, known low-pass (at 100 Hz: −0.02 % and a
1.6 ms lag per section at 2 Hz; the delay identification takes the lag in).

Without the inversion the 8 Hz filter alone takes 2–4 % off a 2 Hz peak (16 N at 730 N). After a
restart of the box (its counter jumps back or far ahead) the first record is taken as it is.

**Settling** (:class:`Settle`, after the filter inversion, before the gain): the gauges respond
to a load change at once and then lose the fraction ρ of it with the time constant τ (a
first-order anelastic relaxation, as strain-gauge datasheets describe creep/relaxation; §6.2.4:
the reading settled 3 N below after a rapid step against a spring)::

    x = G_i·(F − R),   τ·dR/dt = ρ·F − R          (F the load, R the part lost, N)

The static gain G (the static test: a settled reading) is G_i·(1 − ρ), so a fast load reads up
to 1/(1 − ρ) too high. In reading units (r = G_i·R, N) the recursion per record j for a load
held over the step (exact then, whatever the number of box ticks n_j between records)::

    β_j = exp(−n_j / (7000 Hz · τ))
    r_j = (β_j·r_{j−1} + (1 − β_j)·ρ·x_j) / (1 − (1 − β_j)·ρ)
    s_j = (1 − ρ)·(x_j + r_j)                      (= G·F_j: the settled-equivalent reading)

so F_cal = (s − b)/G is the load on the reference scale. A held load gives s = x once settled
(DC gain 1, so a constant offset passes unchanged); the first record and a restart are taken as
settled (r = ρ·x/(1 − ρ)). A step of the reading that is no load (a software bias taken while
streaming) leaves a transient of ρ times that step, decaying with τ.

**Creep** is a second such term, slow (minutes; strain-gauge datasheets' "creep"): the static
gain, taken on settled loads, includes it, so without it a fast load reads high by its fraction
too. :class:`Settling` inverts the terms in turn, the faster first — in series, where the
gauges lose both in parallel (x = G_i·(F − R₁ − R₂)): the two differ by ρ₁·ρ₂ of a load change
(≈ 2·10⁻⁶ for the cell's figures, < 0.002 N at 730 N). Both terms come from the calibration
procedure's spring step (:func:`loadcomp.calibration.settling.identify_settling`; the creep
only when its hold is long enough to resolve it).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

from loadcomp.processing.timeline import DEFAULT_MAX_JUMP, FT_CLOCK_HZ, WRAP32

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
Num = TypeVar("Num", float, FloatArray)
"""A float, or a float64 array (the formulas below take either)."""
Ticks = TypeVar("Ticks", int, IntArray)
"""An int, or an int64 array."""


@dataclass(frozen=True, slots=True)
class LoadCellCalibration:
    """Static gain/offset, the box's low-pass to invert (``filter_hz`` None: none), the RDT
    rate the configuration expects (``rate_hz`` None: whatever the box streams) and the gauges'
    settling to invert (fraction ρ ``settle_fraction``, time constant ``settle_time_s`` s;
    ρ = 0 or no time: none) and their slow creep (``creep_fraction``, ``creep_time_s``, the
    same way)."""

    gain: float = 1.0
    offset_n: float = 0.0
    filter_hz: float | None = None
    rate_hz: float | None = None
    filter_stages: int = 1
    regularise_hz: float | None = None
    settle_fraction: float = 0.0
    settle_time_s: float | None = None
    creep_fraction: float = 0.0
    creep_time_s: float | None = None

    @property
    def settling_terms(self) -> tuple[tuple[float, float | None], ...]:
        """(ρ, τ s) of the settling, then of the creep (:class:`Settling`'s order)."""
        return ((self.settle_fraction, self.settle_time_s),
                (self.creep_fraction, self.creep_time_s))

    def calibrate(self, x: FloatArray) -> FloatArray:
        """De-filtered reading → force on the reference scale, N."""
        return (x - self.offset_n) / self.gain


def stage_hz(cutoff_hz: float, stages: int) -> float:
    """Cutoff of each of ``stages`` identical first-order sections whose cascade is −3 dB at
    ``cutoff_hz`` (Hz)."""
    if stages < 1:
        raise ValueError(f"stages must be ≥ 1, got {stages}")
    return cutoff_hz / math.sqrt(2.0 ** (1.0 / stages) - 1.0)


def step_ticks(ft_sequence: IntArray, previous: int | None) -> IntArray:
    """Box clock ticks (7 kHz) from each record to the one before (0: no usable previous one —
    the first record, or a restart of the box)."""
    n = len(ft_sequence)
    d = np.empty(n, dtype=np.int64)
    d[0] = 0 if previous is None else _ticks(int(ft_sequence[0]), previous)
    d[1:] = _ticks(ft_sequence[1:], ft_sequence[:-1])
    return d


def _ticks(seq: Ticks, before: Ticks) -> Ticks:
    """Box ticks from the record at ``before`` to the one at ``seq`` (0 when the counter jumped
    back or far ahead: a restart); ints or int64 arrays alike."""
    d = (seq - before) % WRAP32
    return d * (d <= DEFAULT_MAX_JUMP)


class Defilter:
    """Inverse of the box's low-pass (module docstring) over successive chunks."""

    __slots__ = ("_inv", "_prev_seq", "_prev_y", "_reg")

    def __init__(self, filter_hz: float | None, stages: int = 1,
                 regularise_hz: float | None = None) -> None:
        k = -2.0 * math.pi / FT_CLOCK_HZ
        self._inv = [] if filter_hz is None else [k * stage_hz(filter_hz, stages)] * stages
        self._reg = [] if filter_hz is None or regularise_hz is None else \
            [k * regularise_hz] * stages
        self._prev_y: list[float] | None = None  # last value at each level of the chain
        self._prev_seq: int | None = None

    def run(self, y: FloatArray, ft_sequence: IntArray) -> FloatArray:
        """The filter's inputs for readings ``y`` taken at box ticks ``ft_sequence``."""
        y = np.asarray(y, dtype=np.float64)
        if len(y) == 0:
            return y
        if len(y) == 1 and self._prev_y is not None and self._prev_seq is not None:
            return self._one(float(y[0]), int(ft_sequence[0]))
        ticks = step_ticks(ft_sequence, self._prev_seq)
        self._prev_seq = int(ft_sequence[-1])
        prev = self._prev_y
        levels: list[float] = []
        x = y  # every section returns a new array: the input is never written
        for i, k in enumerate(self._inv):
            p = float(x[0]) if prev is None else prev[i]
            levels.append(float(x[-1]))
            x = _invert(x, p, np.exp(k * ticks), ticks)
        for i, k in enumerate(self._reg):
            out = None if prev is None else prev[len(self._inv) + i]
            x = _forward(x, out, np.exp(k * ticks), ticks)
            levels.append(float(x[-1]))
        self._prev_y = levels
        return x

    def _one(self, y: float, seq: int) -> FloatArray:
        """:meth:`run` for a single record after the first (the live path: one per message),
        the same operations in the same order on floats — the same bits — without the arrays'
        fixed cost."""
        assert self._prev_seq is not None and self._prev_y is not None
        ticks = _ticks(seq, self._prev_seq)  # 0 (a restart): the record taken as it is
        self._prev_seq = seq
        prev = self._prev_y
        levels: list[float] = []
        x = y
        for i, k in enumerate(self._inv):
            levels.append(x)
            if ticks:
                x = _section_input(x, prev[i], float(np.exp(k * ticks)))
        for i, k in enumerate(self._reg):
            b = float(np.exp(k * ticks)) if ticks else 0.0
            x = _step(b, _input_share(b, x), prev[len(self._inv) + i])
            levels.append(x)
        self._prev_y = levels
        return np.array([x])


class Settle:
    """Inverse of the gauges' settling (module docstring): readings → the settled-equivalent
    readings (N) over successive chunks, on the box's ticks (``ft_sequence``)."""

    __slots__ = ("_k", "_prev_r", "_prev_seq", "_rho")

    def __init__(self, fraction: float, time_s: float | None) -> None:
        if not 0.0 <= fraction < 1.0:
            raise ValueError(f"settling fraction must be in [0, 1), got {fraction}")
        if time_s is not None and time_s <= 0:
            raise ValueError(f"settling time must be > 0 s, got {time_s}")
        self._rho = fraction if time_s is not None else 0.0
        self._k = 0.0 if time_s is None else -1.0 / (FT_CLOCK_HZ * time_s)
        self._prev_r: float | None = None  # the lost part r at the last record, N
        self._prev_seq: int | None = None

    @property
    def active(self) -> bool:
        return self._rho > 0.0

    def run(self, x: FloatArray, ft_sequence: IntArray) -> FloatArray:
        """The settled-equivalent readings for de-filtered readings ``x`` (N) at box ticks
        ``ft_sequence``."""
        x = np.asarray(x, dtype=np.float64)
        if not self.active or len(x) == 0:
            return x  # nothing inverted: the readings themselves (not written here)
        if len(x) == 1 and self._prev_r is not None and self._prev_seq is not None:
            return self._one(float(x[0]), int(ft_sequence[0]))
        ticks = step_ticks(ft_sequence, self._prev_seq)
        self._prev_seq = int(ft_sequence[-1])
        rho = self._rho
        fresh = ticks == 0
        if self._prev_r is None:
            fresh[0] = True
        a, share = _settle_coefficients(np.exp(self._k * ticks), rho)
        a = np.where(fresh, 0.0, a)
        c = np.where(fresh, _settled_share(rho), share) * x
        r = _recursion(a, c, 0.0 if self._prev_r is None else self._prev_r)
        self._prev_r = float(r[-1])
        return _settled(x, r, rho)

    def _one(self, x: float, seq: int) -> FloatArray:
        """:meth:`run` for a single record after the first (the live path: one per message),
        the same operations in the same order on floats — the same bits — without the arrays'
        fixed cost."""
        assert self._prev_seq is not None and self._prev_r is not None
        ticks = _ticks(seq, self._prev_seq)
        self._prev_seq = seq
        rho = self._rho
        if ticks == 0:  # a restart: taken as settled
            a, share = 0.0, _settled_share(rho)
        else:
            a, share = _settle_coefficients(float(np.exp(self._k * ticks)), rho)
        r = _step(a, share * x, self._prev_r)
        self._prev_r = r
        return np.array([_settled(x, r, rho)])


class Settling:
    """The gauges' settling terms (:class:`Settle` each, (ρ, τ s); ρ = 0 or no τ: none)
    inverted in turn over successive chunks, in the order given (the faster first: module
    docstring)."""

    __slots__ = ("_terms",)

    def __init__(self, terms: Sequence[tuple[float, float | None]]) -> None:
        self._terms = [s for s in (Settle(f, t) for f, t in terms) if s.active]

    @property
    def active(self) -> bool:
        return bool(self._terms)

    def run(self, x: FloatArray, ft_sequence: IntArray) -> FloatArray:
        """The settled-equivalent readings for de-filtered readings ``x`` (N) at box ticks
        ``ft_sequence`` (no term: ``x`` itself)."""
        for term in self._terms:
            x = term.run(x, ft_sequence)
        return x


# The formulas, each written once. They take floats or float64 arrays alike (the arrays of a
# chunk, or one record's floats on the live path: the same operations in the same order, so the
# same bits). β: a step's decay factor (module docstring).

def _section_input(y: Num, before: Num, beta: Num) -> Num:
    """A first-order section's input from its output ``y`` and its output ``before`` it."""
    return (y - beta * before) / (1.0 - beta)


def _input_share(beta: Num, x: Num) -> Num:
    """A first-order section's output share of its input ``x`` over a step of decay β."""
    return (1.0 - beta) * x


def _settle_coefficients(beta: Num, rho: float) -> tuple[Num, Num]:
    """(a, k) of the settling's recursion r_j = a·r_{j−1} + k·x_j over a step of decay β."""
    d = 1.0 - (1.0 - beta) * rho
    return beta / d, (1.0 - beta) * rho / d


def _settled_share(rho: float) -> float:
    """k of a record taken as settled (the first, or after a restart: r = ρ·x/(1 − ρ))."""
    return rho / (1.0 - rho)


def _settled(x: Num, r: Num, rho: float) -> Num:
    """The settled-equivalent reading from the reading ``x`` and the lost part ``r``."""
    return (1.0 - rho) * (x + r)


def _step(a: Num, c: Num, prev: Num) -> Num:
    """One step of u_j = a_j·u_{j−1} + c_j."""
    return c + a * prev


def _invert(y: FloatArray, before0: float, beta: FloatArray, ticks: IntArray) -> FloatArray:
    """One section's input x from its outputs y (y before them: ``before0``)."""
    before = np.empty(len(y))
    before[1:] = y[:-1]
    before[0] = before0
    with np.errstate(divide="ignore", invalid="ignore"):
        x = _section_input(y, before, beta)
    return np.where(ticks == 0, y, x)


def _forward(x: FloatArray, prev: float | None, beta: FloatArray, ticks: IntArray) -> FloatArray:
    """One first-order section's outputs for inputs x held over each step (a restart, or no
    previous output: the output starts at the input)."""
    b = np.where(ticks == 0, 0.0, beta)
    if prev is None:
        b[0] = 0.0
    return _recursion(b, _input_share(b, x), 0.0 if prev is None else prev)


def _recursion(a: FloatArray, c: FloatArray, prev: float) -> FloatArray:
    """u_j = a_j·u_{j−1} + c_j from u_{−1} = ``prev``: one banded triangular solve (LAPACK
    ``dtbtrs``; the same bits in any chunk split)."""
    from scipy.linalg.lapack import dtbtrs

    rhs = c.copy()
    rhs[0] = _step(a[0], c[0], prev)
    ab = np.empty((2, len(c)))
    ab[0] = 1.0
    ab[1, :-1] = -a[1:]
    ab[1, -1] = 0.0
    out, info = dtbtrs(ab, rhs[:, None], uplo="L", diag="U")
    if info != 0:
        raise RuntimeError(f"dtbtrs failed ({info})")
    return np.asarray(out[:, 0])


__all__ = ["FT_CLOCK_HZ", "Defilter", "LoadCellCalibration", "Settle", "Settling", "stage_hz",
           "step_ticks"]
