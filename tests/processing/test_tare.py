"""Tare: only from a stationary free-air window before the start, refused otherwise."""

from __future__ import annotations

import numpy as np

from loadcomp.processing.tare import TareKeeper, TareSettings, evaluate_tare

ST = TareSettings(expected_mass_kg=4.5, mass_tolerance_kg=0.3)
REST = -4.5 * 9.80665


def test_a_stationary_window_tares_the_tool_mass() -> None:
    rng = np.random.default_rng(0)
    res = evaluate_tare(0, (REST + rng.normal(0, 0.15, 1000)).tolist(),
                        [620.0 + 1e-3 * (i % 2) for i in range(250)], ST)
    assert res.ok
    assert abs(res.m_tool_kg - 4.5) < 0.01
    assert res.t_apply_ns == ST.apply_after_ns


def test_windows_that_are_not_stationary_are_refused() -> None:
    rng = np.random.default_rng(1)
    noisy = (REST + rng.normal(0, 3.0, 1000)).tolist()
    r1 = evaluate_tare(0, noisy, [620.0] * 250, ST)
    assert not r1.ok and "force std" in r1.reason
    moving = list(np.linspace(620.0, 615.0, 250))
    r2 = evaluate_tare(0, [REST] * 1000, moving, ST)
    assert not r2.ok and "pose moved" in r2.reason
    # in contact with the preload: a steady window, but the mass is wrong
    r3 = evaluate_tare(0, [REST + 5.0] * 1000, [600.0] * 250, ST)
    assert not r3.ok and "kg" in r3.reason
    r4 = evaluate_tare(0, [REST] * 5, [620.0] * 250, ST)
    assert not r4.ok and "too few" in r4.reason
    assert "not compensated" in r1.describe()


def test_the_spread_is_that_of_block_means_so_defiltered_noise_passes_but_a_push_does_not() -> None:
    """At 7 kHz the filter inversion turns the box's output noise into several N per sample:
    the 20 ms means (140 samples here) see through it, but not through a slow push."""
    rng = np.random.default_rng(2)
    white = REST + rng.normal(0, 5.0, 7000)
    assert not evaluate_tare(0, white.tolist(), [620.0] * 250, ST).ok  # per sample
    assert evaluate_tare(0, white.tolist(), [620.0] * 250, ST, block=140).ok
    push = white + 3.0 * np.sin(np.linspace(0, np.pi, 7000))  # someone leaning on the tool
    res = evaluate_tare(0, push.tolist(), [620.0] * 250, ST, block=140)
    assert not res.ok and "force std" in res.reason


def test_the_keeper_waits_for_both_streams_and_applies_after_the_state_wait() -> None:
    st = TareSettings()
    k = TareKeeper(st)
    t0 = 3_000_000_000
    t_f = np.arange(2950, dtype=np.int64) * 1_000_000  # forces every 1 ms up to 2.949 s
    for a in range(0, 2950, 7):  # in chunks of any size
        k.add_forces(t_f[a:a + 7], np.full(len(t_f[a:a + 7]), REST))
    k.on_running(t0, True, horizon_ns=2_949_000_000)
    assert not k.results and k.pending_from() == t0 + st.apply_after_ns  # poses lag behind
    k.add_poses(np.arange(800, dtype=np.int64) * 4_000_000, np.full(800, 620.0))  # to 3.196 s
    assert len(k.results) == 1 and k.results[0].ok and k.pending_from() is None
    assert k.at(t0 + st.apply_after_ns - 1) is None
    assert k.at(t0 + st.apply_after_ns) is k.results[0]
    assert k.late_states == 0


def test_a_test_state_arriving_after_the_state_wait_is_counted() -> None:
    k = TareKeeper(TareSettings())
    k.on_running(1_000_000_000, True, horizon_ns=1_200_000_000)
    assert k.late_states == 1


def test_the_study_tare_is_taken_at_the_contact_dwell_with_the_preload_on() -> None:
    """mode contact-dwell: the 0.2 s at rest at the contact point before the first compression."""
    st = TareSettings(apply_after_ns=0)
    k = TareKeeper(st, mode="contact-dwell", cycles=(5.0, 300_000_000))
    t0 = 1_000_000_000
    t_p = np.arange(0, 6_000_000_000, 4_000_000, dtype=np.int64)
    s = t_p / 1e9
    # at rest at 620 mm until 1.5 s, approach to 600 mm by 2.0 s, dwell to 2.5 s, then
    # compressions of 50 mm at 1 Hz
    z = np.where(s < 1.5, 620.0, np.where(s < 2.0, 620.0 - 40.0 * (s - 1.5), 600.0))
    comp = s >= 2.5
    z = np.where(comp, 600.0 - 25.0 * (1 - np.cos(2 * np.pi * (s - 2.5))), z)
    t_f = np.arange(0, 6_000_000_000, 1_000_000, dtype=np.int64)
    sf = t_f / 1e9
    f = np.where(sf < 1.9, REST, REST + 5.0)  # the preload is on from the contact on
    k.on_running(t0, True, horizon_ns=0)
    k.add_forces(t_f, f)
    k.add_poses(t_p, z)
    assert len(k.results) == 1
    r = k.results[0]
    assert r.ok and r.samples == 200
    assert r.f_rest_n == REST + 5.0  # the study's flaw: the preload is taken for tool weight
