"""Spring force law, preload zero point, bottoming-out, arm compliance and backlash."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from loadcomp.sim import KGF_N, CellModel, CellParams
from loadcomp.sim.objects import SPRINGS, Compliance, solve_contact, spring_for

from .conftest import make


@pytest.mark.parametrize(("name", "rate"), [("TA22", 14.60), ("TA48", 8.98)])
def test_spring_law_with_preload_zero_point(name: str, rate: float) -> None:
    spring = spring_for(make(test_object=name))
    assert spring is not None
    assert SPRINGS[name][0] == rate
    f = spring.force(np.array([0.0, 10.0, 50.0, 80.0]))
    np.testing.assert_allclose(f, 5.0 + rate * np.array([0.0, 10.0, 50.0, 80.0]))
    # above the zero point the force falls linearly to 0 over preload/rate mm
    above = 5.0 / rate
    np.testing.assert_allclose(spring.force(np.array([-above / 2, -above, -above - 1, -20.0])),
                               [2.5, 0.0, 0.0, 0.0], atol=1e-12)


def test_free_air_has_no_spring() -> None:
    assert spring_for(CellParams(test_object="free")) is None
    model = CellModel(CellParams(test_object="free"))
    t = np.linspace(0, model.timeline_s, 5000)
    assert np.all(model.truth_arrays(t).contact_force_n == 0.0)


def test_custom_spring_bottoms_out() -> None:
    p = CellParams(test_object="custom", custom_rate_n_mm=30.0, custom_free_length_mm=100.0,
                   custom_solid_length_mm=40.0, solid_stiffness_n_mm=2000.0)
    spring = spring_for(p)
    assert spring is not None
    solid = spring.solid_depth_mm
    assert solid == pytest.approx(60.0 - 5.0 / 30.0)
    f = spring.force(np.array([solid - 1.0, solid, solid + 1.0]))
    assert f[1] == pytest.approx(1800.0)
    assert f[1] - f[0] == pytest.approx(30.0)
    assert f[2] - f[1] == pytest.approx(2000.0)


def test_custom_spring_rejects_solid_longer_than_free() -> None:
    with pytest.raises(ValueError):
        spring_for(CellParams(test_object="custom", custom_free_length_mm=50.0,
                              custom_solid_length_mm=60.0))


@pytest.mark.parametrize(("kgf", "expected_mm"), [(73.0, 0.85), (45.0, 0.34)])
def test_compliance_deflection(kgf: float, expected_mm: float) -> None:
    d, d1, _ = Compliance(CellParams())(np.array([kgf * KGF_N]))
    assert d[0] == pytest.approx(expected_mm, abs=0.01)
    assert d1[0] > 0
    assert Compliance(CellParams())(np.array([0.0]))[0][0] == 0.0


@pytest.mark.parametrize(("obj", "expected_mm"), [("TA22", 0.85), ("TA48", 0.34)])
def test_static_state_true_tool_less_deep(obj: str, expected_mm: float) -> None:
    p = make(test_object=obj)
    st_ = CellModel(p).static_state(50.0)
    assert st_.deviation_mm == pytest.approx(expected_mm, abs=0.03)
    assert st_.true_depth_mm == pytest.approx(50.0 - st_.deviation_mm)
    spring = spring_for(p)
    assert spring is not None
    # equilibrium: the force is the spring force at the true depth
    assert st_.contact_force_n == pytest.approx(float(spring.force(
        np.array([st_.true_depth_mm]))[0]), rel=1e-9)
    assert st_.reading_tared_n == pytest.approx(1.0056 * st_.contact_force_n)


@settings(max_examples=60, deadline=None)
@given(depth=st.floats(-10.0, 75.0), obj=st.sampled_from(["TA22", "TA48", "custom"]))
def test_solve_contact_is_consistent(depth: float, obj: str) -> None:
    p = make(test_object=obj, custom_rate_n_mm=30.0, custom_free_length_mm=100.0,
                   custom_solid_length_mm=40.0)
    spring = spring_for(p)
    comp = Compliance(p)
    assert spring is not None
    f, dlt, _, _ = solve_contact(spring, comp, np.array([depth]), np.zeros(1), np.zeros(1))
    assert f[0] >= 0
    assert f[0] == pytest.approx(float(spring.force(np.array([depth - dlt[0]]))[0]),
                                 rel=1e-9, abs=1e-9)
    if f[0] > 0:
        assert dlt[0] == pytest.approx(float(comp(f)[0][0]), rel=1e-12)
