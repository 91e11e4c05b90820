"""Streams vs arrays, seeding, noise independence, EGM timing/noise, F/T rest reading and bias."""

from __future__ import annotations

import math

import numpy as np
import pytest

from loadcomp.sim import BLOCK, G_M_S2, CellModel, CellParams, case_params

from .conftest import quiet


def test_egm_stream_equals_arrays(ta22_model: CellModel) -> None:
    arr = ta22_model.egm_arrays(duration_s=(BLOCK + 300) * ta22_model.params.egm_period_s)
    n = len(arr)  # across a block boundary; the ticks are on the controller's clock
    assert n == math.ceil(ta22_model.ctrl.clock.device_scalar(
        (BLOCK + 300) * ta22_model.params.egm_period_s) / ta22_model.params.egm_period_s)
    s = ta22_model.egm_stream()
    got = [s.next() for _ in range(n)]
    assert [g.k for g in got] == list(range(n))
    assert np.array_equal([g.t_s for g in got], arr.t_s)
    assert np.array_equal([g.t_ctrl_s for g in got], arr.t_ctrl_s)
    assert np.array_equal([g.z_mm for g in got], arr.z_mm)
    assert np.array_equal([g.planned_z_mm for g in got], arr.planned_z_mm)
    assert np.array_equal([g.joints_deg for g in got], arr.joints_deg)
    assert np.array_equal([g.truth.a_true_mm_s2 for g in got], arr.truth.a_true_mm_s2)
    assert np.array_equal([g.truth.contact_force_n for g in got], arr.truth.contact_force_n)
    assert got[-1].x_mm == ta22_model.params.tcp_x_mm


@pytest.mark.parametrize("rate", [1000.0, 7000.0])
def test_ft_stream_equals_arrays(ta22_model: CellModel, rate: float) -> None:
    arr = ta22_model.ft_arrays(rate, duration_s=(2 * BLOCK + 10) / rate)
    n = len(arr)  # across two block boundaries (the box's own clock sets the count)
    assert abs(n - (2 * BLOCK + 10)) <= 0.01 * n
    s = ta22_model.ft_stream(rate)
    got = [s.next() for _ in range(n)]
    assert np.array_equal([g.ft_sequence for g in got], arr.ft_sequence)
    assert np.array_equal([g.t_sent_s for g in got], arr.t_sent_s)
    assert np.array_equal(np.array([g.counts for g in got]), arr.counts)
    assert np.array_equal([g.status for g in got], arr.status)
    assert np.array_equal([g.t_s for g in got], arr.t_s)
    assert np.array_equal([g.truth.z_true_mm for g in got], arr.truth.z_true_mm)


def test_ft_default_rate_and_limit() -> None:
    m = CellModel(CellParams(rdt_rate_hz=2000.0))
    assert m.ft_stream().rate_hz == 2000.0
    assert m.ft_arrays().rate_hz == 2000.0
    with pytest.raises(ValueError):
        m.ft_stream(8000.0)


def test_same_seed_identical_different_seed_differs() -> None:
    a, b = CellModel(CellParams(seed=3)), CellModel(CellParams(seed=3))
    c = CellModel(CellParams(seed=4))
    fa, fb, fc = (m.ft_arrays(duration_s=2.0) for m in (a, b, c))
    ea, eb, ec = (m.egm_arrays(duration_s=2.0) for m in (a, b, c))
    assert np.array_equal(fa.counts, fb.counts) and np.array_equal(ea.z_mm, eb.z_mm)
    assert np.array_equal(ea.t_s, eb.t_s)
    assert not np.array_equal(fa.counts, fc.counts)
    assert not np.array_equal(ea.t_s, ec.t_s)
    assert np.array_equal(fa.truth.z_true_mm, fc.truth.z_true_mm)  # truth has no noise


def test_noise_independent_of_other_calls() -> None:
    m = CellModel(CellParams(seed=7))
    ref = m.ft_stream()
    ref_counts = [ref.next().counts for _ in range(500)]
    m2 = CellModel(CellParams(seed=7))
    egm = m2.egm_stream()
    other = m2.ft_stream(7000.0)
    ft = m2.ft_stream()
    got = []
    for _ in range(500):
        egm.next()
        other.next()
        m2.truth(1.0)
        got.append(ft.next().counts)
    assert got == ref_counts


def test_egm_jitter_noise_and_quantisation() -> None:
    p = CellParams(seed=1)
    m = CellModel(p)
    e = m.egm_arrays()
    jit = e.t_s - m.egm_tick_s(e.k)
    assert jit.min() >= 0 and jit.max() <= 4 * p.egm_jitter_s + 1e-12
    assert jit.mean() == pytest.approx(p.egm_jitter_s * np.sqrt(2 / np.pi), rel=0.05)
    q = e.z_mm / p.egm_quantum_mm
    np.testing.assert_allclose(q, np.rint(q), atol=1e-6)
    noise = e.z_mm - e.truth.z_encoder_mm
    comps = m.compressions()
    run = (e.truth.t_s > comps[20].t_start_s) & (e.truth.t_s < comps[-1].t_end_s)
    sig = e.truth.z_encoder_mm[run]
    snr = 20 * np.log10((sig - sig.mean()).std() / noise[run].std())
    assert 85 < snr < 95


def test_rest_reading_is_minus_m_g() -> None:
    p = quiet(ft_gain_error=0.0)
    m = CellModel(p)
    f = m.ft_stream().next()
    fz = f.counts[2] / (p.fz_raw_sign * p.counts_per_force)
    assert fz == pytest.approx(-p.tool_mass_kg * G_M_S2, abs=1e-5)
    assert f.counts[2] > 0  # default sign: raw Fz = −(compression)·cpf
    assert f.status == 0
    assert f.counts[:2] == (0, 0) and f.counts[3:] == (0, 0, 0)
    # with noise: the mean over the idle is still −m·g·(1 + gain)
    m2 = CellModel(CellParams(tool_mass_kg=3.0))
    fa = m2.ft_arrays(duration_s=2.5)
    fz2 = m2.ft_newtons(fa.counts)[:, 2]
    assert fz2.mean() == pytest.approx(-3.0 * G_M_S2 * 1.0056, abs=0.01)  # the settled gain


def test_reading_formula_in_motion() -> None:
    """Unfiltered, noise-free, no relaxation: Fz = (1 + gain)·(F_object − m·(g + a))."""
    p = case_params("TA48-50mm-120cpm", quiet(ft_filter_index=0, ft_relax_fraction=0.0,
                                              ft_creep_fraction=0.0))
    m = CellModel(p)
    fa = m.ft_arrays(duration_s=12.0)
    fz = m.ft_newtons(fa.counts)[:, 2]
    tr = fa.truth
    expect = 1.0056 * (tr.contact_force_n - p.tool_mass_kg * (G_M_S2 + tr.a_true_mm_s2 * 1e-3))
    np.testing.assert_allclose(fz, expect, atol=1e-5)


def test_bias_zeroes_current_reading() -> None:
    m = CellModel(CellParams(seed=2))
    raw = m.ft_arrays(duration_s=0.2).counts
    s = m.ft_stream()
    for _ in range(50):
        s.next()
    s.bias()
    after = np.array([s.next().counts for _ in range(100)])
    np.testing.assert_array_equal(after + raw[49], raw[50:150])
    assert abs(after[:, 2].mean()) < 0.05 * m.params.counts_per_force  # ≈ 0 N (noise only)
    fresh = m.ft_stream()
    fresh.bias()  # before any read: zero at the next reading
    assert fresh.next().counts == (0, 0, 0, 0, 0, 0)
