"""The inverse of the gauges' settling (``Settle``) against an independent forward model: exact
for a load held over each step, close for a smooth one, the same however the samples come in
chunks, and in its place in the force front (after the filter inversion, before the gain); the
settling and the slow creep inverted in series (``Settling``) against the gauges losing both in
parallel."""

from __future__ import annotations

import math

import numpy as np
import pytest

from loadcomp.processing.loadcell import Settle, Settling

RHO, TAU = 0.0032, 1.5
G_I = 1.0056 / (1.0 - RHO)  # immediate gain; the settled (static) one is 1.0056


def _gauges(f: np.ndarray, terms: tuple[tuple[float, float], ...] = ((RHO, TAU),)
            ) -> np.ndarray:
    """Forward model at 7 kHz ticks, written out sample by sample: each R_k relaxes towards
    ρ_k·F with τ_k (the load held over each tick), in parallel, and the gauges read
    G_i·(F − ΣR_k), G_i = 1.0056/(1 − Σρ_k) (the settled, static gain 1.0056); settled at the
    start."""
    a = [1.0 - math.exp(-1.0 / (7000.0 * tau)) for _, tau in terms]
    r = [rho * f[0] for rho, _ in terms]
    g_i = 1.0056 / (1.0 - sum(rho for rho, _ in terms))
    out = np.empty(len(f))
    for m, fm in enumerate(f):
        if m:
            r = [rk + ak * (rho * fm - rk) for rk, ak, (rho, _) in zip(r, a, terms, strict=True)]
        out[m] = g_i * (fm - sum(r))
    return out


def _step_load(n_records: int, every: int) -> np.ndarray:
    """A load held over each record's ``every`` ticks: free air, a rapid press, a hold."""
    f = np.full(n_records, -60.0)
    f[300:550] = np.linspace(-60.0, 730.0, 250)
    f[550:] = 730.0
    return np.repeat(f, every)


@pytest.mark.parametrize("every", [7, 1])  # 1 kHz and 7 kHz records
def test_settle_gives_the_settled_reading_of_a_held_load_exactly(every: int) -> None:
    f_tick = _step_load(6000, every)
    g = _gauges(f_tick)
    pick = np.arange(every - 1, len(f_tick), every)  # the record at the end of its ticks
    seq = (123 + pick).astype(np.int64)
    s = Settle(RHO, TAU).run(g[pick], seq)
    settled = (1.0 - RHO) * G_I * f_tick[pick]
    assert np.max(np.abs(s - settled)) < 1e-9
    # what the inversion removes: right after the 0.25 s press the reading is nearly ρ·step
    # too high (a little has settled during the press)
    assert 0.85 < (g[pick][560] - settled[560]) / (RHO * G_I * 790.0) < 1.0


def test_settle_is_close_for_a_load_that_moves_within_a_record() -> None:
    t = np.arange(7 * 6000) / 7000.0
    f = 365.0 * (1.0 - np.cos(2 * np.pi * 2.0 * t))  # 120 cpm, 730 N peaks, per tick
    g = _gauges(f)
    pick = np.arange(6, len(f), 7)
    s = Settle(RHO, TAU).run(g[pick], pick.astype(np.int64))
    settled = (1.0 - RHO) * G_I * f[pick]
    raw_err = np.max(np.abs(g[pick] - settled)[3000:])
    assert raw_err > 1.0  # the settling costs ≈ 1 N at the peaks
    assert np.max(np.abs(s - settled)[3000:]) < 0.01


def test_settle_in_chunks_over_lost_records_and_restarts() -> None:
    f_tick = _step_load(3000, 7)
    g = _gauges(f_tick)
    pick = np.arange(6, len(f_tick), 7)
    keep = np.r_[0:1000, 1020:3000]  # 20 records of the hold lost: the box clock says how long
    seq = pick[keep].astype(np.int64)
    whole = Settle(RHO, TAU).run(g[pick][keep], seq)
    assert np.max(np.abs(whole - (1 - RHO) * G_I * f_tick[pick][keep])) < 1e-9
    st = Settle(RHO, TAU)
    chunked = np.concatenate([st.run(g[pick][keep][a:a + 29], seq[a:a + 29])
                              for a in range(0, len(seq), 29)])
    assert np.array_equal(chunked, whole)
    # a restart of the box (its counter jumps back): that record is taken as settled
    again = Settle(RHO, TAU)
    again.run(g[pick][:700], seq[:700])
    assert again.run(np.array([500.0]), np.array([5], dtype=np.int64))[0] == 500.0


def test_settle_passes_a_constant_and_is_off_without_a_fraction() -> None:
    seq = np.arange(0, 7000, 7, dtype=np.int64)
    x = np.full(len(seq), -61.5)
    assert np.allclose(Settle(RHO, TAU).run(x, seq), x, rtol=0, atol=1e-12)
    y = np.linspace(0.0, 700.0, len(seq))
    assert np.array_equal(Settle(0.0, TAU).run(y, seq), y)
    assert np.array_equal(Settle(RHO, None).run(y, seq), y)
    with pytest.raises(ValueError):
        Settle(1.0, TAU)
    with pytest.raises(ValueError):
        Settle(RHO, 0.0)


def test_the_force_front_inverts_the_filter_then_the_settling_then_the_gain() -> None:
    from dataclasses import replace

    from loadcomp.processing.front import ForceFront
    from loadcomp.processing.loadcell import LoadCellCalibration
    from loadcomp.processing.settings import NodeSettings
    from loadcomp.processing.streams import WrenchChunk

    f_tick = _step_load(4000, 7)
    g = _gauges(f_tick)
    a = 1.0 - math.exp(-2 * np.pi * 8.0 / 7000.0)  # the box's first-order 8 Hz, per tick
    y = np.empty(len(g))
    y[0] = g[0]
    for m in range(1, len(g)):
        y[m] = y[m - 1] + a * (g[m] - y[m - 1])
    pick = np.arange(6, len(g), 7)
    seq = (pick + 70).astype(np.int64)
    n = len(pick)
    w = WrenchChunk(np.arange(1, n + 1, dtype=np.int64), seq * 1_000_000_000 // 7000,
                    seq * 1_000_000_000 // 7000, seq, y[pick], np.zeros(n, np.int64),
                    np.zeros(n, np.int64))
    st = replace(NodeSettings(), calibration=LoadCellCalibration(
        1.0056, 0.0, 8.0, settle_fraction=RHO, settle_time_s=TAU))
    _, f_cal, _ = ForceFront(st)(w)
    # the filter inversion is exact for a held input only: compare after the press
    assert np.max(np.abs(f_cal - f_tick[pick])[600:]) < 0.01
    plain = replace(st, calibration=replace(st.calibration, settle_fraction=0.0))
    _, f_plain, _ = ForceFront(plain)(w)
    assert f_plain[600] - f_tick[pick][600] > 1.5  # without it: ρ·790 N too high, decaying


CREEP, CREEP_TAU = 0.0005, 120.0


def test_settling_and_creep_in_series_give_the_settled_reading_of_the_parallel_gauges() -> None:
    f_tick = _step_load(20000, 7)  # 20 s: the press, then a hold the creep is still moving in
    g = _gauges(f_tick, ((RHO, TAU), (CREEP, CREEP_TAU)))
    pick = np.arange(6, len(f_tick), 7)
    seq = (40 + pick).astype(np.int64)
    both = Settling([(RHO, TAU), (CREEP, CREEP_TAU)])
    s = both.run(g[pick], seq)
    settled = 1.0056 * f_tick[pick]
    # in series instead of in parallel: off by ρ₁·ρ₂ of the 790 N step at most
    assert np.max(np.abs(s - settled)) < 2.0 * RHO * CREEP * 790.0
    only = Settling([(RHO, TAU)]).run(g[pick], seq)  # the creep left in: high by ≈ ρ₂·step
    assert 0.8 < (only[-1] - settled[-1]) / (CREEP * 1.0056 * 790.0) < 1.0
    chunked = Settling([(RHO, TAU), (CREEP, CREEP_TAU)])
    parts = [chunked.run(g[pick][a:a + 997], seq[a:a + 997]) for a in range(0, len(seq), 997)]
    assert np.array_equal(np.concatenate(parts), s)
    # terms without a fraction or a time are left out; none at all: the readings themselves
    off = Settling([(0.0, TAU), (CREEP, None)])
    assert not off.active
    assert np.array_equal(off.run(g[pick], seq), g[pick])


def test_the_force_front_inverts_the_creep_the_calibration_names() -> None:
    from dataclasses import replace

    from loadcomp.processing.front import ForceFront
    from loadcomp.processing.loadcell import LoadCellCalibration
    from loadcomp.processing.settings import NodeSettings
    from loadcomp.processing.streams import WrenchChunk

    f_tick = _step_load(12000, 7)
    g = _gauges(f_tick, ((RHO, TAU), (CREEP, CREEP_TAU)))
    pick = np.arange(6, len(g), 7)
    seq = (pick + 70).astype(np.int64)
    n = len(pick)
    t = seq * 1_000_000_000 // 7000
    w = WrenchChunk(np.arange(1, n + 1, dtype=np.int64), t, t, seq, g[pick],
                    np.zeros(n, np.int64), np.zeros(n, np.int64))
    cal = LoadCellCalibration(1.0056, 0.0, None, settle_fraction=RHO, settle_time_s=TAU,
                              creep_fraction=CREEP, creep_time_s=CREEP_TAU)
    _, f_cal, _ = ForceFront(replace(NodeSettings(), calibration=cal))(w)
    assert np.max(np.abs(f_cal - f_tick[pick])) < 2.0 * RHO * CREEP * 790.0
    no_creep = replace(cal, creep_fraction=0.0)
    _, f_plain, _ = ForceFront(replace(NodeSettings(), calibration=no_creep))(w)
    assert f_plain[-1] - f_tick[pick][-1] > 0.8 * CREEP * 790.0


def test_one_record_at_a_time_gives_the_bits_of_the_whole_chunk() -> None:
    """The live path feeds one record per message: the settling terms and the filter inversion
    take it apart from the arrays, and must give the same bits as any other chunking — across
    lost records, counter wraps, restarts and a repeated tick."""
    from loadcomp.processing.loadcell import Defilter

    rng = np.random.default_rng(5)
    for _ in range(40):
        n = int(rng.integers(2, 300))
        step = rng.choice([1, 7, 70], size=n)
        seq = (np.cumsum(step) + int(rng.integers(0, 2**32 - 5000))) % 2**32  # may wrap
        k = int(rng.integers(1, n))
        seq[k:] = (seq[k:] - seq[k] + 3) % 2**32  # the box restarts
        j = int(rng.integers(1, n))
        seq[j] = seq[j - 1]  # a repeated tick
        seq = seq.astype(np.int64)
        x = rng.normal(300.0, 200.0, n)
        stages = int(rng.integers(1, 4))
        for make in (lambda: Settling([(RHO, TAU), (CREEP, CREEP_TAU)]),
                     lambda s=stages: Defilter(8.0, s, 100.0), lambda: Defilter(18.0, 1)):
            whole = make().run(x, seq)
            one = make()
            single = np.concatenate([one.run(x[i:i + 1], seq[i:i + 1]) for i in range(n)])
            assert np.array_equal(single, whole)
