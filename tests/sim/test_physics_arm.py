"""The flexible arm: statics (Tables 5.1/5.2) from the same force laws as the dynamics, the
integrator's convergence and energy, the backlash crossed at reversal, the mode."""

from __future__ import annotations

import math

import numpy as np
import pytest

from loadcomp.sim import CellModel, CellParams, case_params
from loadcomp.sim.arm import Arm, ArmConstants, dead_zone_array
from loadcomp.sim.controller import Controller
from loadcomp.sim.objects import spring_for

from .conftest import quiet


@pytest.mark.parametrize(("obj", "deviation_mm", "force_n"), [("TA22", 0.85, 717.0),
                                                              ("TA48", 0.34, 446.0)])
def test_static_deflection_of_tables_5_1_and_5_2(obj: str, deviation_mm: float,
                                                 force_n: float) -> None:
    st = CellModel(CellParams(test_object=obj)).static_state(50.0)
    assert st.deviation_mm == pytest.approx(deviation_mm, abs=0.03)
    assert st.contact_force_n == pytest.approx(force_n + 5.0, rel=0.02)
    assert st.reading_tared_n == pytest.approx(1.0056 * st.contact_force_n)


def test_the_deflection_is_not_proportional_to_load() -> None:
    """Stiff until the contact force reverses the gear (the backlash is crossed), then the
    lost motion: the secant stiffness falls from ≈ 1300 to ≈ 840 N/mm (Tables 5.1/5.2; past
    the crossing it rises again towards the engaged stiffness)."""
    m = CellModel(CellParams(test_object="TA22"))
    pts = [m.static_state(d) for d in (10.0, 20.0, 30.0, 50.0)]
    secant = [s.contact_force_n / s.deviation_mm for s in pts]
    assert secant[0] > 1200 and secant[-1] < 900
    assert all(a > b for a, b in zip(secant, secant[1:], strict=False))


def test_static_state_is_where_the_dynamics_come_to_rest() -> None:
    """One physics: holding a depth, the integrated arm settles on :meth:`static_state`."""
    p = quiet(test_object="TA22")
    m = CellModel.step_test(p, 50.0, hold_s=6.0)
    t_end = m.plan_to_true_s(p.idle_before_s + p.settle_s + p.approach_s + p.contact_dwell_s
                             + 0.25 + 6.0) - 0.01
    tr = m.truth(t_end)
    st = m.static_state(50.0)
    assert p.contact_zero_z_mm - tr.z_true_mm == pytest.approx(st.true_depth_mm, abs=2e-3)
    assert tr.contact_force_n == pytest.approx(st.contact_force_n, abs=0.05)


def _run(p: CellParams, dt: float, t_end: float = 10.0) -> tuple[np.ndarray, np.ndarray,
                                                                   np.ndarray]:
    ctrl = Controller(p)
    arm = Arm(p, spring_for(p), dt)
    t = np.arange(round(t_end / dt) + 1) * dt
    q, vq, _ = ctrl.motor(t)
    q = q - p.contact_zero_z_mm
    r = arm.integrate(arm.rest_state(float(q[0])), q, vq)
    _, a2 = arm.accelerations(r, q[:-1], vq[:-1])
    return t[:-1], r.y[:, 2], a2


@pytest.mark.parametrize("case", ["TA22-50mm-120cpm-8x", "free-80mm-120cpm-8x"])
def test_integrator_converges_at_second_order(case: str) -> None:
    """Exact discretisation with first-order holds: halving the step quarters the error
    against a 20× finer run; at the default 0.5 ms the tool position is within a few µm."""
    p = case_params(case, quiet())
    tr, zr, ar = _run(p, 0.000025)
    errs = []
    for dt in (0.001, 0.0005):
        t, z, a = _run(p, dt)
        sel = t > 5.0
        errs.append((np.abs(z - np.interp(t, tr, zr))[sel].max(),
                     np.std((a - np.interp(t, tr, ar))[sel])))
    assert errs[1][0] < 0.005 and errs[1][1] < 10.0  # mm; mm/s² rms
    assert errs[0][0] / errs[1][0] > 2.8  # second order (4 ideally)


def test_an_undamped_frictionless_arm_keeps_its_energy() -> None:
    """Free vibration of the linear part (no damping, friction or backlash): the integrator
    neither adds nor removes energy over 200 periods of the first mode."""
    p = quiet(test_object="free", arm_mode1_damping=1e-9, arm_mode2_damping=1e-9,
              balancer_friction_n=0.0, backlash_mm=0.0)
    arm = Arm(p, None)
    c = arm.c
    n = 20_000  # 10 s
    q = np.zeros(n + 1)
    start = arm.rest_state(0.0)
    start.v1 = 50.0  # mm/s: a kick on the link
    r = arm.integrate(start, q, np.zeros(n + 1))

    def energy(y: np.ndarray) -> np.ndarray:  # J: kinetic + both springs (about rest)
        z1, v1, z2, v2 = y.T
        e = q[:-1] - z1 + c.e0
        g = dead_zone_array(e, c.b, c.eps2)
        kin = 0.5e-6 * (c.m1 * v1**2 + c.m2 * v2**2)
        spring = 0.5e-3 * (c.k1 * (g - c.e0) ** 2 + c.k2 * (z1 - z2) ** 2)
        return np.asarray(kin + spring)

    en = energy(r.y)
    assert en[0] > 0
    assert np.abs(en / en[0] - 1.0).max() < 2e-3


def test_damping_makes_a_kick_decay() -> None:
    p = quiet(test_object="free")
    arm = Arm(p, None)
    n = 8000  # 4 s
    start = arm.rest_state(0.0)
    start.v1 = 50.0
    r = arm.integrate(start, np.zeros(n + 1), np.zeros(n + 1))
    amp = [np.abs(r.y[i:i + 1000, 2]).max() for i in range(0, n, 1000)]
    assert all(b < a for a, b in zip(amp, amp[1:], strict=False))
    assert amp[-1] < 0.2 * amp[0]


def test_first_mode_is_near_8_hz() -> None:
    """The link on the gear and wrist stiffness: ≈ 8 Hz (the plant study's first mode)."""
    c = ArmConstants.from_params(CellParams())
    k = 1.0 / (1.0 / c.k1 + 1.0 / c.k2) * 1000.0  # N/m
    f = math.sqrt(k / (c.m1 + c.m2)) / (2 * math.pi)
    assert 7.0 < f < 9.0


def test_the_gear_crosses_its_backlash_at_reversal_in_free_air() -> None:
    """The arm's weight holds the gear on one flank; at the start of each down-stroke the
    downward inertia reverses the gear force and the link crosses the backlash (§6.1.9)."""
    p = case_params("free-80mm-100cpm-10x", quiet())
    m = CellModel(p)
    c = m.compressions()[-3]
    t0 = m.plan_to_true_s(c.t_start_s) + p.servo_delay_s
    t = np.linspace(t0, t0 + 0.6, 3000)
    s = m.sample(t)
    e = (s.z_motor - s.z_link) + m.trajectory.arm.c.e0  # gear deflection, mm
    assert e.max() > 0.05  # on the upper flank (carrying the weight)
    assert e.min() < -p.backlash_mm  # crossed onto the lower flank
