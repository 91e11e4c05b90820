"""The study's method on the simulated cell (`campaign --method thesis`) and `thesis-check`."""

from __future__ import annotations

import json
import math

import pytest

from loadcomp.analysis.reference import (
    bottom_depths,
    case_reference,
    reference_force,
    zero_offset,
)
from loadcomp.analysis.thesis import (
    evaluate_case,
    idealised_accel_dev,
    lab_spring_rates,
    step_settling_n,
    thesis_settings,
)
from loadcomp.processing.estimators import PUBLISHED
from loadcomp.runtime.config import PipelineConfig
from loadcomp.sim import CellParams, cell_params
from tests.helpers import loadcomp

CFG = PipelineConfig.model_validate({})


def test_the_study_method_settings() -> None:
    st = thesis_settings(CFG)
    assert tuple(e.name for e in st.estimators) == PUBLISHED
    assert all(e.delay_samples is None for e in st.estimators)  # their published lags
    assert st.tare_mode == "contact-dwell" and st.compliance is None
    assert st.calibration.filter_hz is None and st.calibration.gain == 1.0
    assert not st.align_clocks and st.ts_s == 0.004


def test_reference_is_rate_times_depth_with_its_uncertainty() -> None:
    import numpy as np

    t = np.arange(0, 2_000_000_000, 1_000_000, dtype=np.int64)
    d = 25.0 * (1 - np.cos(2 * math.pi * t * 1e-9))  # two 1 s strokes, 50 mm deep
    b = bottom_depths(t, d, [(0, 1_000_000_000), (1_000_000_000, 2_000_000_000)])
    np.testing.assert_allclose(b, 50.0, atol=1e-4)
    zero, u0 = zero_offset(t, np.full(len(t), 0.25), 0, 100_000_000)
    assert zero == 0.25 and u0 == 0.0
    r = reference_force(14.6, 0.01, 50.0, 0.002)
    assert r.force_n == pytest.approx(730.0)
    assert r.u_force_n == pytest.approx(math.hypot(50 * 0.01, 14.6 * 0.002))
    c = case_reference(14.6, 0.01, np.array([49.9, 50.1]), 0.0)
    assert c.depth_mm == pytest.approx(50.0) and c.u_rel > 0
    with pytest.raises(ValueError):
        zero_offset(t, d, 0, 5_000_000)


def test_lab_spring_rates_come_from_the_static_test() -> None:
    rates = lab_spring_rates(cell_params(CFG))
    assert rates["TA22"].rate_n_mm == pytest.approx(14.60, rel=2e-3)  # §5.4: 14.599
    assert rates["TA48"].rate_n_mm == pytest.approx(8.98, rel=2e-3)  # §5.4: 8.981
    assert 0 < rates["TA22"].u_rate_n_mm / rates["TA22"].rate_n_mm < 1e-3


@pytest.fixture(scope="module")
def spring_case() -> object:
    return evaluate_case(CFG, "TA22-50mm-100cpm-45x", 3, lab_spring_rates(cell_params(CFG)))


def test_a_spring_case_the_study_way(spring_case: object) -> None:
    o = spring_case
    rows = {r["estimator"]: r for r in o.rows}  # type: ignore[attr-defined]
    assert set(rows) == {"none", *PUBLISHED}
    assert all(r["method"] == "thesis" and r["correction"] is None for r in rows.values())
    assert rows["none"]["n"] == 30
    unc = rows["none"]["mean_dev_pct"]
    assert unc < -2.0  # the inertia, uncompensated
    for e in PUBLISHED:  # compensation helps even the study's way
        assert abs(rows[e]["mean_dev_pct"]) < abs(unc)
        assert rows[e]["u95_kgf"] > 0
    assert o.dyn_depth_mm < 0  # type: ignore[attr-defined]  # the arm overshoots


def test_a_free_air_case_the_study_way() -> None:
    o = evaluate_case(CFG, "free-80mm-100cpm-45x", 4, {})
    rows = {r["estimator"]: r for r in o.rows}
    assert rows["none"]["mean_dev_pct"] is None and rows["none"]["free_air"]
    assert rows["none"]["mean_dev_kgf"] < -2.0
    assert max(o.accel_excess) > 0  # the tool's peaks beyond the generated profile
    assert all(v > 0 for v in o.accel_dev.values())


def test_idealised_simulation_study() -> None:
    dev = idealised_accel_dev(80.0, 120.0, CellParams())
    assert set(dev) == set(PUBLISHED) and all(v > 0 for v in dev.values())


def test_load_cell_step() -> None:
    settle, step = step_settling_n(CellParams())
    assert 2.0 < settle < 4.0 and step > 700


def test_campaign_thesis_cli_json() -> None:
    out = loadcomp("campaign", "--method", "thesis", "--json", "--case", "TA48-50mm-80cpm-40x",
                   "--jobs", "1", timeout=300)
    rows = json.loads(out.stdout)
    assert {r["estimator"] for r in rows} == {"none", *PUBLISHED}
    assert all(r["method"] == "thesis" for r in rows)
    assert {"case", "estimator", "causal", "mean_dev_kgf", "mean_dev_pct", "u95_kgf",
            "correction", "pass"} <= set(rows[0])
    bad = loadcomp("campaign", "--method", "nope", check=False)
    assert bad.returncode == 2


@pytest.mark.slow
def test_thesis_check_json() -> None:
    """The whole check: every finding is reported beside the study's figure; the ones the
    simulated cell meets are asserted here (the others are the report's open points)."""
    proc = loadcomp("thesis-check", "--json", timeout=900, check=False)
    assert proc.returncode in (0, 1)
    doc = json.loads(proc.stdout)
    assert doc["ok"] is (proc.returncode == 0)
    f = {x["name"]: x for x in doc["findings"]}
    assert all(set(x) == {"name", "thesis", "value", "ok"} for x in doc["findings"])
    assert len(f) >= 18
    held = [n for n in f if n.startswith(("static ", "load cell after", "dynamic depth",
                                          "springs: compensated", "TA22 80 mm",
                                          "80 mm/120 cpm free air"))]
    assert len(held) == 8
    for n in held:
        assert f[n]["ok"], (n, f[n]["value"])
