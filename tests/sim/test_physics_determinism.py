"""One physics for every consumer: the same bits whoever asks first, in any order."""

from __future__ import annotations

import numpy as np

from loadcomp.sim import CellModel, case_params


def test_robot_and_netft_simulators_see_the_same_motion() -> None:
    """robot_sim builds the model and reads EGM first; netft_sim reads the F/T first: the
    integrated arm and so every truth sample are the same bits."""
    p = case_params("TA22-50mm-120cpm-12x")
    a, b = CellModel(p), CellModel(p)
    egm_a = a.egm_arrays()
    ft_b = b.ft_arrays()
    ft_a = a.ft_arrays()
    egm_b = b.egm_arrays()
    assert np.array_equal(egm_a.z_mm, egm_b.z_mm)
    assert np.array_equal(egm_a.truth.a_true_mm_s2, egm_b.truth.a_true_mm_s2)
    assert np.array_equal(ft_a.counts, ft_b.counts)
    assert np.array_equal(ft_a.truth.contact_force_n, ft_b.truth.contact_force_n)


def test_evicted_blocks_are_recomputed_bit_for_bit() -> None:
    p = case_params("free-80mm-100cpm-30x")
    ref = CellModel(p, cache_s=60.0).trajectory  # the whole 20 s kept
    ref.integrate_until(20.0)
    small = CellModel(p, cache_s=0.5).trajectory  # two blocks kept
    small.integrate_until(20.0)
    assert small.cache_blocks == 2 and len(small._cache) <= 2
    assert len(ref._cache) == len(ref._starts) - 1 > 70
    for b in (1, 5, 12):  # evicted long ago: recomputed from its stored start
        x, y = small.block(b), ref.block(b)
        assert np.array_equal(x.z2, y.z2) and np.array_equal(x.a2, y.a2)


def test_a_different_seed_changes_noise_and_strokes_not_the_arm() -> None:
    p = case_params("TA22-50mm-100cpm-10x")
    a = CellModel(p)
    b = CellModel(p.model_copy(update={"seed": 9}))
    assert not np.array_equal(a.ft_arrays(duration_s=8).counts, b.ft_arrays(duration_s=8).counts)
    q = np.array([c.reached_encoder_depth_mm for c in a.compressions()])
    r = np.array([c.reached_encoder_depth_mm for c in b.compressions()])
    assert not np.array_equal(q, r)  # the path's stroke-to-stroke repeatability is seeded
    np.testing.assert_allclose(q, r, rtol=0.02)
