"""The validation campaign on two short cases: rows, ablations, what each correction buys."""

from __future__ import annotations

import json

import pytest

from loadcomp.analysis.campaign import CORRECTIONS, run_campaign
from loadcomp.runtime.config import PipelineConfig
from loadcomp.sim import CellParams
from tests.helpers import loadcomp


def test_campaign_rows_and_ablations() -> None:
    cfg = PipelineConfig.model_validate({})
    res = run_campaign(cfg, cases=["TA22-80mm-120cpm-40x", "free-50mm-100cpm-40x"],
                       estimators=("diff", "kf", "rts"), jobs=2)  # the same rows as jobs=1
    rows = res.rows
    assert {"case", "estimator", "causal", "mean_dev_kgf", "mean_dev_pct", "u95_kgf",
            "correction"} <= set(rows[0])
    main = {(r["case"], r["estimator"]): r for r in rows if r["correction"] is None}
    assert all(r["method"] == "loadcomp" and r["sensors"] == "egm+ft" for r in rows)
    assert abs(res.identification.egm.period_s - 4.032e-3) < 4e-6  # calibrated, not nominal
    assert main[("TA22-80mm-120cpm-40x", "none")]["mean_dev_kgf"] < -1.0  # the inertia
    assert main[("TA22-80mm-120cpm-40x", "rts")]["causal"] is False
    assert res.best in ("diff", "kf")
    assert main[("free-50mm-100cpm-40x", res.best)]["mean_dev_pct"] is None
    abl = {(r["case"], r["estimator"], r["correction"]): r["mean_dev_kgf"] for r in rows
           if r["correction"] is not None}
    assert {k[2] for k in abl} == set(CORRECTIONS)
    spring = "TA22-80mm-120cpm-40x"
    on = main[(spring, res.best)]["mean_dev_kgf"]
    for corr in ("tare-with-preload", "no-gain-calibration", "no-filter-inversion"):
        assert abs(abl[(spring, res.best, corr)] - on) > 0.05, corr  # each correction acts
    # kf lags most (≈ 11 samples of its own, plus the streams' offset); diff about one
    assert res.delays["kf"] > res.delays["diff"] + 5.0


def test_campaign_cli_json_with_a_free_air_reference_run() -> None:
    out = loadcomp("campaign", "--json", "--case", "TA48-50mm-80cpm-35x", "-e", "diff",
                   "--jobs", "1", "--free-air-reference")
    rows = json.loads(out.stdout)
    assert any(r["estimator"] == "none" for r in rows)
    assert any(r["correction"] == "no-time-alignment" for r in rows)
    main = {r["estimator"]: r for r in rows
            if r["correction"] is None and r["method"] == "loadcomp"}
    ref = {r["estimator"]: r for r in rows if r["method"] == "loadcomp+free-air-ref"}
    assert set(ref) == {"none", "diff"}
    for name, r in ref.items():
        assert r["reference_run"] == "free-50mm-80cpm-35x"
        assert r["mean_dev_kgf"] == pytest.approx(
            main[name]["mean_dev_kgf"] - r["reference_dev_kgf"], abs=1e-9)
        assert r["u95_kgf"] > main[name]["u95_kgf"]  # the reference's own uncertainty added
    # the free-air run of the same motion holds most of the inertia the load cell reads
    raw = main["none"]["mean_dev_kgf"]
    assert raw < -1.0 and abs(ref["none"]["mean_dev_kgf"]) < 0.25 * abs(raw)


def test_perturbations_move_each_dynamic_parameter_both_ways() -> None:
    from loadcomp.analysis.perturb import PERTURBED, perturbations
    from loadcomp.sim import CellParams

    base = CellParams()
    pert = dict(perturbations(base))
    assert pert.pop("nominal") == {}
    for n in PERTURBED:
        v = getattr(base, n)
        assert pert.pop(f"{n}×0.8") == {n: type(v)(v * 0.8)}
        assert pert.pop(f"{n}×1.2") == {n: type(v)(v * 1.2)}
    s = base.ft_filter_stages
    assert set(pert) == {f"ft_filter_stages={s - 1}", f"ft_filter_stages={s + 1}"}


def test_a_perturbation_row_takes_each_estimators_worst_case_either_way() -> None:
    from loadcomp.analysis.perturb import worst_by_estimator

    rows = [{"estimator": "none", "mean_dev_kgf": -3.0},  # uncompensated: not an estimator's
            {"estimator": "diff", "mean_dev_kgf": 0.10},
            {"estimator": "diff", "mean_dev_kgf": -0.25},
            {"estimator": "arm", "mean_dev_kgf": None}, {"estimator": "arm", "mean_dev_kgf": 0.05}]
    assert worst_by_estimator(rows) == {"diff": 0.25, "arm": 0.05}
    assert worst_by_estimator([]) == {}


def test_the_generalisation_set_lies_outside_the_lab_cases_and_spans_the_working_range(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """``campaign --generalise``: cases none of the 15 has (depth–rate pairs, the custom
    spring), over the working range, with other seeds — the CLI hands exactly those on."""
    from typer.testing import CliRunner

    from loadcomp.analysis import campaign
    from loadcomp.commands.cli import app
    from loadcomp.sim import GENERALISATION_SEED, case_params, generalisation_cases
    from loadcomp.sim.cases import validation_cases

    cases = generalisation_cases()
    steps = [case_params(c, CellParams()) for c in cases]
    lab = {(p.test_object, p.procedure[0].depth_mm, p.procedure[0].rate_cpm)
           for p in (case_params(c, CellParams()) for c in validation_cases())}
    pairs = [(p.test_object, p.procedure[0].depth_mm, p.procedure[0].rate_cpm) for p in steps]
    assert not set(pairs) & lab
    assert {o for o, _, _ in pairs} == {"free", "TA22", "TA48", "custom"}
    assert min(d for _, d, _ in pairs) == 30 and max(d for _, d, _ in pairs) >= 70
    assert min(r for _, _, r in pairs) == 60 and max(r for _, _, r in pairs) == 140
    assert GENERALISATION_SEED > len(validation_cases())  # seeds the 15 cases never take
    seen: dict[str, object] = {}

    def fake(cfg: PipelineConfig, **kw: object) -> object:
        seen.update(kw)
        raise ValueError("stop here")

    monkeypatch.setattr(campaign, "run_campaign", fake)
    out = CliRunner().invoke(app, ["campaign", "--generalise", "--json"])
    assert out.exit_code == 2 and seen["cases"] == cases and seen["seed"] == GENERALISATION_SEED
    out = CliRunner().invoke(app, ["campaign", "--generalise", "--seed", "7", "--json"])
    assert seen["seed"] == 7
