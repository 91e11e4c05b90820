"""The simulation study (signals, noise, metrics, rows) and its CLI, and the timing bench CLI."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from loadcomp.analysis import study
from loadcomp.analysis.study import (
    add_noise,
    case_rng,
    ci95_halfwidth,
    compression_acceleration,
    compression_signal,
    evaluate,
    noise_sigma,
    peak_deviations,
    run_study,
)
from loadcomp.commands.study import parse_param, register

TS = 0.004
JSON_KEYS = {
    "depth_mm",
    "rate_cpm",
    "snr_db",
    "estimator",
    "rmse_mm_s2",
    "peak_dev_mm_s2",
    "peak_dev_ci95_mm_s2",
}


# ------------------------------------------------------------------ signal
def test_compression_signal_shape_and_values() -> None:
    t, x, a = compression_signal(50.0, 100.0, 30, TS, 0.5)
    f = 100.0 / 60.0
    assert len(t) == len(x) == len(a) == int(round((0.5 + 30 / f) / TS)) + 1
    np.testing.assert_allclose(np.diff(t), TS)
    rest = t < 0.5
    assert np.all(x[rest] == 0.0) and np.all(a[rest] == 0.0)
    assert x.min() == pytest.approx(-50.0, abs=1e-9)  # bottoms at −d (on the grid at 100 cpm)
    assert x.max() == pytest.approx(0.0, abs=1e-12)
    assert a.max() == pytest.approx(4 * 50.0 * math.pi**2 * f**2, rel=1e-9)


def test_analytical_acceleration_is_the_second_derivative() -> None:
    t, x, a = compression_signal(80.0, 120.0, 5, 0.0005, 0.25)
    num = (x[2:] - 2 * x[1:-1] + x[:-2]) / 0.0005**2
    np.testing.assert_allclose(num, a[1:-1], atol=2e-3 * np.abs(a).max())


def test_acceleration_at_arbitrary_times_matches_the_grid() -> None:
    t, _, a = compression_signal(80.0, 80.0, 3, TS, 0.5)
    np.testing.assert_allclose(compression_acceleration(t, 80.0, 80.0, 0.5, 3), a)
    assert compression_acceleration(np.array([10.0]), 80.0, 80.0, 0.5, 3)[0] == 0.0  # after end


def test_bad_signal_arguments() -> None:
    with pytest.raises(ValueError):
        compression_signal(0.0, 100.0)
    with pytest.raises(ValueError):
        compression_signal(50.0, 100.0, n_compressions=0)


# ------------------------------------------------------------------ noise
def test_noise_is_seeded() -> None:
    x = compression_signal(50.0, 100.0, 5)[1]
    n1 = add_noise(x, 60.0, np.random.default_rng(1)) - x
    n1b = add_noise(x, 60.0, np.random.default_rng(1)) - x
    n2 = add_noise(x, 60.0, np.random.default_rng(2)) - x
    np.testing.assert_array_equal(n1, n1b)
    assert not np.allclose(n1, n2)
    c1 = add_noise(x, 60.0, case_rng(5, 50.0, 100.0, 60.0))
    c2 = add_noise(x, 60.0, case_rng(5, 50.0, 100.0, 80.0))
    assert not np.allclose(c1, c2)


@pytest.mark.parametrize("snr", [100.0, 80.0, 60.0, 20.0])
def test_measured_snr_matches(snr: float) -> None:
    x = compression_signal(80.0, 100.0, 200)[1]
    noise = add_noise(x, snr, np.random.default_rng(3)) - x
    measured = 10 * math.log10(np.mean(x**2) / np.mean(noise**2))
    assert measured == pytest.approx(snr, abs=0.1)
    assert noise_sigma(x, snr) == pytest.approx(math.sqrt(np.mean(x**2) / 10 ** (snr / 10)))


# ------------------------------------------------------------------ metrics
def test_ci95_halfwidth() -> None:
    v = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    assert ci95_halfwidth(v) == pytest.approx(2.7764451 * math.sqrt(2.5) / math.sqrt(5), rel=1e-6)
    assert math.isnan(ci95_halfwidth(np.array([1.0])))


def test_peak_deviations() -> None:
    t, _, a = compression_signal(50.0, 100.0, 10, TS, 0.5)
    assert np.max(np.abs(peak_deviations(t, a, 50.0, 100.0, 10, 0.5))) < 1e-9
    a_peak = 4 * 50.0 * math.pi**2 * (100 / 60) ** 2
    dev = peak_deviations(t, 1.1 * a, 50.0, 100.0, 10, 0.5)
    assert len(dev) == 10
    np.testing.assert_allclose(dev, 0.1 * a_peak, rtol=1e-9)


def test_evaluate_raw_and_matched() -> None:
    t, _, a = compression_signal(80.0, 100.0, 10, TS, 0.5)  # bottoms on the sample grid
    m0 = evaluate(t, a, a, 0.0, 80.0, 100.0, 10, 0.5, TS)
    assert m0.rmse_mm_s2 == 0.0 and m0.rmse_matched_mm_s2 == 0.0 and m0.n_peaks == 10
    late = np.concatenate([np.zeros(3), a[:-3]])  # the truth, three samples late
    m3 = evaluate(t, late, a, 3.0, 80.0, 100.0, 10, 0.5, TS)
    assert m3.rmse_mm_s2 > 500.0
    assert m3.rmse_matched_mm_s2 < 1e-6
    assert abs(m3.peak_dev_mm_s2) < 1e-6  # the peak search window covers the lag


def test_peak_metric_grid_bias_at_120_cpm() -> None:
    """At 120 cpm the bottoms fall half-way between samples: even the sampled truth misses the
    analytical peak, by a''·(Ts/2)²/2 ≈ −10 mm/s² at 80 mm (a floor of the published metric)."""
    t, _, a = compression_signal(80.0, 120.0, 10, TS, 0.5)
    dev = peak_deviations(t, a, 80.0, 120.0, 10, 0.5)
    w2 = (2 * math.pi * 2.0) ** 2
    expected = -(w2 + 4 * w2) * 2 * 80.0 * math.pi**2 * 4.0 * (TS / 2) ** 2 / 2
    np.testing.assert_allclose(dev, expected, rtol=0.01)


# ------------------------------------------------------------------ the study
def test_run_study_rows_for_a_small_grid() -> None:
    rows = run_study(
        depths_mm=[50.0],
        rates_cpm=[80.0, 120.0],
        snrs_db=[80.0],
        estimators=["diff", "kf", "harmonic", "rts"],
        n_compressions=5,
    )
    assert len(rows) == 8
    by = {(r.rate_cpm, r.estimator): r for r in rows}
    for r in rows:
        assert r.n_peaks == 5 and r.rmse_mm_s2 > 0 and math.isfinite(r.peak_dev_ci95_mm_s2)
    assert by[(80.0, "rts")].causal is False and by[(80.0, "diff")].causal is True
    assert by[(120.0, "kf")].delay_samples > 5  # the published kf lags
    # the better estimators beat the published ones on this case
    for rate in (80.0, 120.0):
        assert by[(rate, "harmonic")].rmse_mm_s2 < by[(rate, "diff")].rmse_mm_s2 / 3
        assert by[(rate, "rts")].rmse_matched_mm_s2 < by[(rate, "kf")].rmse_matched_mm_s2


def test_case_noise_does_not_depend_on_the_grid() -> None:
    kw = {"depths_mm": [80.0], "rates_cpm": [100.0], "estimators": ["diff"], "n_compressions": 4}
    alone = run_study(snrs_db=[60.0], **kw)
    among = run_study(snrs_db=[80.0, 60.0], **kw)
    assert alone[0] == among[1]
    assert run_study(snrs_db=[60.0], seed=99, **kw)[0] != alone[0]


def test_trajectory_aware_estimators_get_the_case_rate() -> None:
    traces: list[study.CaseTrace] = []
    run_study([50.0], [120.0], [100.0], ["harmonic"], n_compressions=3, traces=traces)
    est = study.build_estimator("harmonic", TS, 120.0)
    assert est.rate_cpm == 120.0  # type: ignore[attr-defined]
    forced = study.build_estimator("harmonic", TS, 120.0, {"rate_cpm": 90.0})
    assert forced.rate_cpm == 90.0  # type: ignore[attr-defined]
    assert len(traces) == 1 and set(traces[0].a_est) == {"harmonic"}


def test_run_study_rejects_unknown_estimators() -> None:
    with pytest.raises(ValueError, match="unknown estimator"):
        run_study(estimators=["nope"])


def test_json_rows_shape() -> None:
    rows = run_study([50.0], [100.0], [80.0], ["diff", "savgol"], n_compressions=3)
    data = json.loads(json.dumps(study.rows_to_json(rows)))
    assert isinstance(data, list) and len(data) == 2
    for row in data:
        assert JSON_KEYS <= set(row)
        assert isinstance(row["estimator"], str)
        assert all(isinstance(row[k], float) for k in JSON_KEYS - {"estimator"})


# ------------------------------------------------------------------ the CLI
@pytest.fixture
def cli() -> typer.Typer:
    app = typer.Typer()
    bench = typer.Typer()
    app.add_typer(bench, name="bench")
    register(app, bench)
    return app


def test_parse_param() -> None:
    assert parse_param("savgol.window=31") == ("savgol", "window", 31)
    assert parse_param("kf.j_max_mm_s3=2e5") == ("kf", "j_max_mm_s3", 2e5)
    assert parse_param("x.flag=true") == ("x", "flag", True)
    with pytest.raises(typer.BadParameter):
        parse_param("window=31")


def test_cli_study_json(cli: typer.Typer) -> None:
    args = ["study", "--depth", "50", "--rate", "100", "--snr", "80", "-e", "diff", "-e", "savgol"]
    res = CliRunner().invoke(
        cli, [*args, "--compressions", "3", "--json", "-p", "savgol.window=31"]
    )
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert [r["estimator"] for r in data] == ["diff", "savgol"]
    assert data[1]["params"] == {"window": 31}
    assert all(JSON_KEYS <= set(r) for r in data)


def test_cli_study_table_and_plots(cli: typer.Typer, tmp_path: Path) -> None:
    args = ["study", "--depth", "80", "--rate", "120", "--snr", "80", "--compressions", "3"]
    res = CliRunner().invoke(cli, [*args, "--causal-only", "--plot", str(tmp_path / "fig")])
    assert res.exit_code == 0, res.output
    assert "harmonic" in res.stdout and "RMSE" in res.stdout and "rts" not in res.stdout
    pngs = sorted(p.name for p in (tmp_path / "fig").glob("*.png"))
    assert pngs == ["estimates_d80_r120_snr80.png", "summary_snr80.png"]
    assert all((tmp_path / "fig" / p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)


def test_cli_study_errors(cli: typer.Typer) -> None:
    assert CliRunner().invoke(cli, ["study", "-e", "nope"]).exit_code == 2
    assert CliRunner().invoke(cli, ["study", "-e", "diff", "-p", "diff.r=3"]).exit_code == 2
    assert CliRunner().invoke(cli, ["study", "-p", "nope.r=3"]).exit_code == 2


def test_cli_bench_json_shape(cli: typer.Typer) -> None:
    args = ["bench", "estimators", "-e", "diff", "-e", "rts", "--n-updates", "200"]
    args += ["--repeats", "1", "--batch-samples", "2000", "--baseline-samples", "100", "--json"]
    res = CliRunner().invoke(cli, args)
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert set(data["estimators"]) == {"diff", "rts"}
    assert set(data["estimators"]["diff"]) == {"update_us", "batch_samples_per_s"}
    assert data["estimators"]["diff"]["update_us"] > 0
    assert data["estimators"]["rts"]["update_us"] is None  # non-causal: no streaming update
    assert data["estimators"]["rts"]["batch_samples_per_s"] > 0
    assert set(data["baselines"]) == {"filterpy_kf_update_us", "fcfe_linalg_update_us"}
    assert all(v > 0 for v in data["baselines"].values())


def test_cli_bench_table(cli: typer.Typer) -> None:
    args = ["bench", "estimators", "-e", "kf", "--n-updates", "200", "--repeats", "1"]
    res = CliRunner().invoke(cli, [*args, "--batch-samples", "2000", "--baseline-samples", "100"])
    assert res.exit_code == 0, res.output
    assert "kf" in res.stdout and "filterpy" in res.stdout
