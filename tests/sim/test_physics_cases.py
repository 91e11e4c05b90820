"""Case names and the sim-check figures."""

from __future__ import annotations

import json

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from loadcomp.analysis.simcheck import SimCheckReport, run_simcheck
from loadcomp.sim import CellParams, case_name, case_params, validation_cases


@pytest.mark.parametrize(("name", "obj", "depth", "rate", "count"), [
    ("TA22-50mm-120cpm", "TA22", 50.0, 120.0, 60),
    ("TA48-50mm-80cpm", "TA48", 50.0, 80.0, 60),
    ("free-80mm-100cpm", "free", 80.0, 100.0, 60),
    ("ta22-62.5mm-110cpm-10x", "TA22", 62.5, 110.0, 10),
    ("custom-70mm-60cpm", "custom", 70.0, 60.0, 60),
])
def test_case_params(name: str, obj: str, depth: float, rate: float, count: int) -> None:
    p = case_params(name)
    assert p.test_object == obj
    (step,) = p.procedure
    assert (step.depth_mm, step.rate_cpm, step.count) == (depth, rate, count)


def test_case_params_keeps_base_fields() -> None:
    base = CellParams(seed=9, tool_mass_kg=3.2, rdt_rate_hz=2000.0)
    p = case_params("TA48-50mm-100cpm", base)
    assert (p.seed, p.tool_mass_kg, p.rdt_rate_hz) == (9, 3.2, 2000.0)
    assert base.test_object == "TA22"  # base untouched


@pytest.mark.parametrize("bad", ["TA22-50-120cpm", "TA99-50mm-120cpm", "TA22_50mm_120cpm",
                                 "free-80mm", "TA22-50mm-120cpm-x", ""])
def test_bad_case_names(bad: str) -> None:
    with pytest.raises(ValueError):
        case_params(bad)


def test_validation_cases() -> None:
    cases = validation_cases()
    assert len(cases) == 15 and len(set(cases)) == 15
    for c in cases:
        p = case_params(c)
        assert case_name(p.test_object, p.procedure[0].depth_mm, p.procedure[0].rate_cpm) == c
    assert "TA48-50mm-120cpm" in cases and "free-80mm-80cpm" in cases
    assert not any(c.startswith("TA48-80mm") for c in cases)


@pytest.fixture(scope="module")
def report() -> SimCheckReport:
    return run_simcheck()


def test_simcheck_targets_hold(report: SimCheckReport) -> None:
    assert report.ok
    spring = [c for c in report.cases if c.error_pct is not None]
    assert len(spring) == 9
    for c in spring:
        assert 2.0 <= -c.error_pct_or0() <= 8.0, c.case
    worst = max(spring, key=lambda c: -c.error_pct_or0())
    assert worst.case == "TA48-50mm-100cpm"  # the planner limits 120 cpm (§6.1.8)
    by = {f.name: f for f in report.figures}
    assert by["TA22 50 mm static: encoder − true depth"].value == pytest.approx(0.85, abs=0.05)
    assert by["TA48 50 mm static: encoder − true depth"].value == pytest.approx(0.34, abs=0.05)
    assert by["TA22 50 mm static: reading above the scale"].value == pytest.approx(0.41, abs=0.03)


def test_simcheck_free_air_dip_is_inertia(report: SimCheckReport) -> None:
    """In free air the reading's lowest value is the tool's inertia: −m·a, with a the tool's
    largest upward acceleration (rounded by the box's filter; the arm's ringing and the
    reshaped strokes put that maximum off the bottom at 120 cpm)."""
    for c in report.cases:
        if c.test_object == "free":
            assert c.dip_n < 0
            assert 0.7 < -c.dip_n / c.inertial_true_n < 1.05, c.case


def test_simcheck_with_a_light_tool_misses_the_low_end() -> None:
    """The check can fail: a 2 kg tool's inertia is below 2 % at 80 cpm."""
    rep = run_simcheck(CellParams(tool_mass_kg=2.0))
    assert not rep.ok


def test_simcheck_command_json(report: SimCheckReport, monkeypatch: pytest.MonkeyPatch) -> None:
    """The command prints the check's report (the one computed above: the command's own
    computation is :func:`run_simcheck` with the seed it was given)."""
    import loadcomp.analysis.simcheck as simcheck
    from loadcomp.commands.simcheck import register

    seeds: list[int] = []

    def computed(base: CellParams | None = None) -> SimCheckReport:
        assert base is not None and base == CellParams(seed=base.seed)
        seeds.append(base.seed)
        return report

    monkeypatch.setattr(simcheck, "run_simcheck", computed)
    app, bench = typer.Typer(), typer.Typer()

    @app.callback()
    def _cb() -> None:
        """test app"""

    register(app, bench)
    res = CliRunner().invoke(app, ["sim-check", "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert data["ok"] is True
    assert all({"name", "value", "unit", "target", "lo", "hi", "ok"} <= set(f)
               for f in data["figures"])
    assert data == json.loads(json.dumps(report.to_dict()))
    res2 = CliRunner().invoke(app, ["sim-check", "--seed", "4"])
    assert res2.exit_code == 0
    assert "TA48-50mm-100cpm" in res2.output
    assert seeds == [0, 4]


def test_the_calibration_step_presses_holds_and_releases() -> None:
    from loadcomp.sim import CellModel
    from loadcomp.sim.cases import CALIBRATION_STEP

    p = case_params("calibration-step", CellParams(seed=3))
    assert p.test_object == "TA22" and p.procedure == CALIBRATION_STEP and p.seed == 3
    (step,) = p.procedure
    m = CellModel(p)
    assert m.n_compressions == 0  # a press-and-hold row is no compression
    press = [s for s in m.ctrl.segs if s.step == 0]
    assert [s.kind for s in press] == [1, 0, 1, 0]  # quintic, hold, quintic, the pause
    t0 = press[1].t0_s
    assert press[0].period_s == pytest.approx(0.25)  # half a period at 120 cpm
    assert press[2].t0_s - t0 == pytest.approx(step.hold_s)
    t = np.linspace(t0 + 0.01, t0 + step.hold_s - 0.01, 400) + p.servo_delay_s
    z, v, a = m.ctrl.motor(t)
    assert np.allclose(z, p.contact_zero_z_mm - step.depth_mm) and not v.any() and not a.any()
    st = m.ctrl.test_status(t0 + 1.0)
    assert st.running and st.step == 0 and st.depth_mm == 50.0
    tr = m.truth(t0 + step.hold_s - 1.0)  # the spring carries the tool: ≈ 730 N
    assert 600.0 < tr.contact_force_n < 850.0
