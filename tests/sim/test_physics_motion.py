"""Session timeline, RAPID status, depth regulator, encoder vs true motion, kinematic truth."""

from __future__ import annotations

import math

import numpy as np
import pytest

from loadcomp.sim import CellModel, CellParams, ProcedureStep, case_params

from .conftest import quiet


def test_timeline_and_running_flag() -> None:
    p = CellParams()
    m = CellModel(p)
    per = 60.0 / 100.0
    expected_off = (p.idle_before_s + p.settle_s + p.approach_s + p.contact_dwell_s + 60 * per
                    + p.retract_s)
    assert m.t_running_off_s == pytest.approx(expected_off)
    assert m.timeline_s == pytest.approx(expected_off + p.idle_after_s)
    before = m.test_status(p.idle_before_s - 0.01)
    assert not before.running and not before.finished and before.compressions_done == 0
    on = m.test_status(p.idle_before_s + 0.01)
    assert on.running and not on.finished
    mid = m.test_status(p.idle_before_s + p.settle_s + p.approach_s + p.contact_dwell_s
                        + 10.5 * per)
    assert mid.running and mid.step == 0 and mid.compressions_done == 10
    assert (mid.depth_mm, mid.rate_cpm, mid.count) == (50.0, 100.0, 60)
    end = m.test_status(m.timeline_s - 0.01)
    assert not end.running and end.finished and end.compressions_done == 60
    assert m.halted_at_s is None


def test_rest_before_and_after_in_free_air() -> None:
    p = CellParams()
    m = CellModel(p)
    tr = m.truth_arrays(np.array([0.0, p.idle_before_s - 0.1]))
    np.testing.assert_allclose(tr.z_true_mm, p.contact_zero_z_mm + p.clearance_mm, atol=1e-9)
    np.testing.assert_allclose(tr.a_true_mm_s2, 0.0, atol=1e-6)
    end = m.truth_arrays(np.array([m.timeline_s - 0.1]))  # the retract's ringing has died out
    np.testing.assert_allclose(end.z_true_mm, p.contact_zero_z_mm + p.clearance_mm, atol=2e-3)
    assert abs(end.a_true_mm_s2[0]) < 20.0
    assert np.all(tr.contact_force_n == 0) and end.contact_force_n[0] == 0


def test_procedure_table_loops_and_pauses() -> None:
    steps = (ProcedureStep(depth_mm=40, rate_cpm=80, count=5, pause_s=1.0),
             ProcedureStep(depth_mm=60, rate_cpm=120, count=3))
    m = CellModel(CellParams(procedure=steps, loops=2))
    comps = m.compressions()
    assert [c.step for c in comps] == [0] * 5 + [1] * 3 + [0] * 5 + [1] * 3
    assert [c.target_depth_mm for c in comps[:8]] == [40.0] * 5 + [60.0] * 3
    assert comps[5].t_start_s == pytest.approx(comps[4].t_end_s + 1.0)  # pause after step 0
    assert comps[8].t_start_s == pytest.approx(comps[7].t_end_s)  # no pause after step 1
    st = m.test_status(comps[6].t_start_s + 0.1)
    assert (st.step, st.depth_mm, st.rate_cpm, st.count) == (1, 60.0, 120.0, 3)
    with pytest.raises(ValueError):
        CellParams(procedure=tuple(ProcedureStep() for _ in range(7)))


def _encoder_depths(m: CellModel) -> np.ndarray:
    z0 = m.params.contact_zero_z_mm
    out = []
    for c in m.compressions():
        t = np.linspace(c.t_start_s, c.t_end_s, 400) + m.params.servo_delay_s
        out.append(z0 - m.truth_arrays(t).z_encoder_mm.min())
    return np.array(out)


@pytest.mark.parametrize("rate", [80.0, 120.0])
def test_regulator_first_shallow_then_settles(rate: float) -> None:
    m = CellModel(case_params(f"TA22-50mm-{rate:g}cpm"))
    rel = _encoder_depths(m) / 50.0
    assert rel[0] < 0.8 and rel[1] < 0.8  # first compressions shallow
    assert np.all(np.diff(rel[:15]) > 0)  # approaching the target from below
    outside = np.nonzero(np.abs(rel - 1.0) > 0.02)[0]
    assert 12 <= outside[-1] + 1 <= 22  # settles within 2 % after ~15–20 compressions
    assert np.all(np.abs(rel[30:] - 1.0) < 0.01)  # the counted last 30 are settled
    reached = np.array([c.reached_encoder_depth_mm for c in m.compressions()])
    np.testing.assert_allclose(reached / 50.0, rel, atol=2e-3)


def test_tool_overshoots_the_encoder_at_the_bottom(ta22_model: CellModel) -> None:
    """Dynamically the arm's first mode carries the tool past the motor side at the bottom
    (§6.1.8: the robot overshoots), against the static deflection; the contact force is the
    spring's at the true depth (plus its guide's friction)."""
    m = ta22_model
    c = m.compressions()[-5]
    t0 = m.plan_to_true_s(c.t_start_s) + m.params.servo_delay_s
    t = np.linspace(t0, t0 + c.t_end_s - c.t_start_s, 2000)
    tr = m.truth_arrays(t)
    z0 = m.params.contact_zero_z_mm
    enc = z0 - tr.z_encoder_mm.min()
    true = tr.depth_true_mm.max()
    assert 0.4 < true - enc < 3.0
    f = tr.contact_force_n[np.argmax(tr.depth_true_mm)]
    assert f == pytest.approx(5.0 + 14.60 * true, rel=2e-3)
    assert np.all(tr.contact_force_n >= 0) and np.all(tr.depth_true_mm >= 0)


def test_planned_leads_encoder_by_servo_delay(ta22_model: CellModel) -> None:
    m = ta22_model
    c = m.compressions()[-3]
    t = np.linspace(c.t_start_s, c.t_end_s, 6001)
    t = np.array([m.plan_to_true_s(x) for x in t])
    planned_bottom = t[np.argmin(m.planned_z_mm(t))]
    enc_bottom = t[np.argmin(m.truth_arrays(t).z_encoder_mm)]
    assert enc_bottom - planned_bottom == pytest.approx(m.params.servo_delay_s, abs=2e-4)


@pytest.mark.parametrize(("case", "limited"), [("TA22-50mm-80cpm", False),
                                               ("TA22-80mm-120cpm", True)])
def test_executed_stroke_keeps_depth_and_limits_the_bottom(case: str, limited: bool) -> None:
    """The planner keeps the commanded depth (the encoder reaches it) and, for a fast deep
    stroke, lowers the bottom's upward acceleration and raises the downward peak instead."""
    m = CellModel(case_params(case, quiet()))
    c = m.compressions()[-3]
    t0 = m.plan_to_true_s(c.t_start_s) + m.params.servo_delay_s
    t = np.linspace(t0, t0 + c.t_end_s - c.t_start_s, 4001)
    q, _, a = m.ctrl.motor(t)
    assert m.params.contact_zero_z_mm - q.min() == pytest.approx(c.commanded_depth_mm, abs=1e-6)
    w = 2 * math.pi * c.rate_cpm / 60.0
    gen = c.commanded_depth_mm * w * w
    bottom = a[np.argmin(q)]
    if limited:
        assert bottom < 0.7 * gen
        assert -a.min() > 9.0 / 16.0 * gen * 1.1
    else:  # the soft limit (n = 6) shaves ≈ 0.2 % off a stroke demanding half of it
        assert bottom == pytest.approx(gen, rel=4e-3)
        assert -a.min() == pytest.approx(9.0 / 16.0 * gen, rel=4e-3)


def test_bottom_acceleration_order_of_magnitude() -> None:
    """The tool at 50 mm/80 cpm: a ≈ 4π²f²d ≈ 3.5 m/s², a little more (the arm's mode)."""
    m = CellModel(case_params("TA22-50mm-80cpm"))
    c = m.compressions()[-1]
    t0 = m.plan_to_true_s(c.t_start_s) + m.params.servo_delay_s
    t = np.linspace(t0, t0 + c.t_end_s - c.t_start_s, 2000)
    a_max = m.truth_arrays(t).a_true_mm_s2.max() * 1e-3
    nominal = 4 * math.pi**2 * (80 / 60) ** 2 * 0.050
    assert 1.0 * nominal < a_max < 1.3 * nominal


def test_joints_plausible() -> None:
    e = CellModel(CellParams()).egm_arrays(duration_s=1.0)
    j = e.joints_deg
    assert j.shape == (len(e), 6)
    assert np.all(np.isfinite(j))
    np.testing.assert_allclose(j[:, 0], 0.0, atol=1e-9)  # y = 0
    np.testing.assert_allclose(j[:, 1] + j[:, 2] + j[:, 4], 90.0, atol=1e-6)  # tool down
    assert np.all((j[:, 1] > -40) & (j[:, 1] < 85) & (j[:, 4] > 0) & (j[:, 4] < 120))
