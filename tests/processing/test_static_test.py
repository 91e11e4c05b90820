"""Static spring-rate test: numbers checked by hand against the GUM formulas, CLI and errors."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import typer
from pydantic import ValidationError
from typer.testing import CliRunner

from loadcomp.commands.springrate import register
from loadcomp.processing.static_data import load_static_csv
from loadcomp.processing.static_test import (
    Instruments,
    StaticDataError,
    StaticRows,
    spring_rate,
)

DATA = Path(__file__).parents[1] / "data" / "spring_rate_ta22.csv"
HEADER = "robot_depth_mm,interferometer_depth_mm,scale_kgf,loadcell_kgf"
G = 9.81


def _app() -> typer.Typer:
    app = typer.Typer()
    bench = typer.Typer()
    app.add_typer(bench, name="bench")  # two entries, so "spring-rate" is a real sub-command
    register(app, bench)
    return app


def _run(*args: str) -> tuple[int, str]:
    result = CliRunner().invoke(_app(), ["spring-rate", *args])
    return result.exit_code, result.output


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "static.csv"
    p.write_text(text, encoding="utf-8")
    return p


# ---------------------------------------------------------------------------------------------
# hand-checked example (tests/data/spring_rate_ta22.csv)
#   scale  74.42 74.39 74.41 74.38 74.43  -> mean 74.406, Σd² = 0.00172  -> s² = 0.00043
#   interf 50.003 49.998 50.001 49.996 50.002 -> mean 50.000, Σd² = 34e-6 -> s² = 8.5e-6
#   robot  50.87 50.86 50.86 50.85 50.87  -> mean 50.862, Σd² = 280e-6 -> s² = 70e-6


def test_example_interferometer_by_hand() -> None:
    r = spring_rate(load_static_csv(DATA))
    m, x = 74.406, 50.000
    u_m2 = 0.00043 / 5 + (0.043 * 74.406 / 150) ** 2 / 3 + (0.01 / 2) ** 2 / 3
    u_x2 = 8.5e-6 / 5 + (1e-6 * 50.000) ** 2 / 3 + (0.001 / 2) ** 2 / 3
    k = m * G / x
    u_c = math.sqrt((G / x) ** 2 * u_m2 + (m * G / x**2) ** 2 * u_x2)
    assert k == pytest.approx(14.5984572, rel=1e-9)
    assert r.k_n_per_mm == pytest.approx(k, rel=1e-12)
    assert r.u_k_n_per_mm == pytest.approx(u_c, rel=1e-9)
    assert r.u_k_n_per_mm == pytest.approx(0.0031018, rel=1e-4)
    assert r.U95_k_n_per_mm == pytest.approx(2 * u_c, rel=1e-9)
    assert r.mass_kg == pytest.approx(m) and r.depth_mm == pytest.approx(x)
    # sensitivity coefficients and budget
    by = {row.symbol: row for row in r.budget}
    assert list(by) == ["m̄", "δm_dev", "δm_res", "x̄", "δx_dev", "δx_res"]
    for s in ("m̄", "δm_dev", "δm_res"):
        assert by[s].sensitivity == pytest.approx(G / x, rel=1e-12)
    for s in ("x̄", "δx_dev", "δx_res"):
        assert by[s].sensitivity == pytest.approx(-m * G / x**2, rel=1e-12)
    assert by["m̄"].standard_uncertainty == pytest.approx(math.sqrt(0.000086), rel=1e-9)
    assert by["m̄"].dof == 4 and by["m̄"].type == "A"
    assert by["δm_dev"].half_width == pytest.approx(0.02132972, rel=1e-9)
    assert by["δm_dev"].standard_uncertainty == pytest.approx(0.02132972 / math.sqrt(3))
    assert by["δm_res"].half_width == pytest.approx(0.005)
    assert by["δx_dev"].half_width == pytest.approx(5e-5)
    assert by["δx_res"].distribution == "rectangular"
    assert by["δx_res"].contribution_n_per_mm == pytest.approx(
        m * G / x**2 * 0.0005 / math.sqrt(3), rel=1e-9
    )
    assert sum(row.contribution_n_per_mm**2 for row in r.budget) == pytest.approx(u_c**2)
    # Welch–Satterthwaite with ν = 4 for both type A rows
    ca = (G / x) ** 4 * 0.000086**2 / 4 + (m * G / x**2) ** 4 * 1.7e-6**2 / 4
    assert r.nu_eff == pytest.approx(u_c**4 / ca, rel=1e-9)


def test_example_robot_depth_by_hand() -> None:
    r = spring_rate(load_static_csv(DATA), depth="robot")
    m, x = 74.406, 50.862
    u_m2 = 0.00043 / 5 + (0.043 * 74.406 / 150) ** 2 / 3 + (0.01 / 2) ** 2 / 3
    u_x2 = 70e-6 / 5 + (0.01 / 2) ** 2 / 3
    u_c = math.sqrt((G / x) ** 2 * u_m2 + (m * G / x**2) ** 2 * u_x2)
    assert r.depth_source == "robot"
    assert r.k_n_per_mm == pytest.approx(m * G / x, rel=1e-12)
    assert r.k_n_per_mm == pytest.approx(14.351045, rel=1e-6)
    assert r.u_k_n_per_mm == pytest.approx(u_c, rel=1e-9)
    assert [row.symbol for row in r.budget] == ["m̄", "δm_dev", "δm_res", "x̄", "δx_res"]
    assert "robot" in r.budget[3].quantity
    # a robot deviation half-width adds a row with u = a/√3
    r2 = spring_rate(
        load_static_csv(DATA), depth="robot", instruments=Instruments(robot_deviation_mm=0.02)
    )
    u_c2 = math.sqrt(u_c**2 + (m * G / x**2) ** 2 * 0.02**2 / 3)
    assert r2.u_k_n_per_mm == pytest.approx(u_c2, rel=1e-9)
    assert "δx_dev" in [row.symbol for row in r2.budget]


def test_example_gain_deviation_compliance() -> None:
    r = spring_rate(load_static_csv(DATA))
    assert r.loadcell_gain == pytest.approx(74.8224 / 74.406, rel=1e-12)
    assert (r.loadcell_gain - 1) * 100 == pytest.approx(0.56, abs=0.005)
    assert r.depth_deviation_mm == pytest.approx(0.862, rel=1e-9)
    assert r.compliance_mm_per_kgf == pytest.approx(0.862 / 74.406, rel=1e-9)
    # robot − interferometer per row: .867 .862 .859 .854 .868, Σd² = 134e-6 -> s² = 33.5e-6;
    # the correlated type A is s(diff)/√n, much smaller than the uncorrelated √(u_r² + u_i²)
    u_dev2 = 33.5e-6 / 5 + (0.01 / 2) ** 2 / 3 + (5e-5) ** 2 / 3 + (0.001 / 2) ** 2 / 3
    assert r.u_depth_deviation_mm == pytest.approx(math.sqrt(u_dev2), rel=1e-9)
    # gain: linearised residuals l_i − γ·s_i give the correlated type A; plus scale type B
    rows = load_static_csv(DATA)
    g = r.loadcell_gain
    res = rows.loadcell_kgf - g * rows.scale_kgf
    u_a = float(np.std(res, ddof=1)) / math.sqrt(5) / 74.406
    u_b2 = (g / 74.406) ** 2 * ((0.043 * 74.406 / 150) ** 2 / 3 + 0.005**2 / 3)
    assert r.u_loadcell_gain == pytest.approx(math.sqrt(u_a**2 + u_b2), rel=1e-9)
    assert r.r_mass_depth > 0.9  # the example's mass follows its depth


@pytest.mark.parametrize(
    ("seed", "depth"), [(1, "interferometer"), (2, "robot"), (3, "interferometer")]
)
def test_uncertainties_matches_explicit_gum_formula(seed: int, depth: str) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 12))
    x_i = rng.uniform(5, 80) + rng.normal(0, 0.01, n)
    m_i = rng.uniform(5, 140) + rng.normal(0, 0.05, n)
    rows = StaticRows.from_sequences(x_i + 0.5, x_i, m_i, m_i * 1.01)
    inst = Instruments(
        scale_resolution_kg=float(rng.uniform(0.001, 0.1)),
        scale_deviation_kg=float(rng.uniform(0.0, 0.2)),
        interferometer_deviation_ppm=float(rng.uniform(0, 5)),
        interferometer_resolution_mm=float(rng.uniform(0, 0.01)),
        robot_resolution_mm=float(rng.uniform(0.001, 0.1)),
        robot_deviation_mm=float(rng.uniform(0, 0.05)),
    )
    r = spring_rate(rows, depth="robot" if depth == "robot" else "interferometer", instruments=inst)
    m = float(np.mean(m_i))
    xs = x_i + 0.5 if depth == "robot" else x_i
    x = float(np.mean(xs))
    u_m2 = (
        np.var(m_i, ddof=1) / n
        + (inst.scale_deviation_kg * m / 150) ** 2 / 3
        + (inst.scale_resolution_kg / 2) ** 2 / 3
    )
    if depth == "robot":
        u_xb2 = inst.robot_deviation_mm**2 / 3 + (inst.robot_resolution_mm / 2) ** 2 / 3
    else:
        u_xb2 = (inst.interferometer_deviation_ppm * 1e-6 * x) ** 2 / 3 + (
            inst.interferometer_resolution_mm / 2
        ) ** 2 / 3
    u_x2 = np.var(xs, ddof=1) / n + u_xb2
    u_c = math.sqrt((G / x) ** 2 * u_m2 + (m * G / x**2) ** 2 * u_x2)
    assert r.k_n_per_mm == pytest.approx(m * G / x, rel=1e-12)
    assert r.u_k_n_per_mm == pytest.approx(u_c, rel=1e-9)
    assert r.n == n


def test_scale_deviation_scales_with_load() -> None:
    rows = load_static_csv(DATA)
    at_load = spring_rate(rows, instruments=Instruments(scale_deviation_at_kg=74.406))
    dev = {row.symbol: row for row in at_load.budget}["δm_dev"]
    assert dev.half_width == pytest.approx(0.043)  # unscaled certificate figure at its own load


def test_identical_rows_type_b_only() -> None:
    rows = StaticRows.from_sequences([50.9, 50.9], [50.0, 50.0], [74.4, 74.4], [74.8, 74.8])
    r = spring_rate(rows)
    u_m2 = (0.043 * 74.4 / 150) ** 2 / 3 + 0.005**2 / 3
    u_x2 = (50e-6) ** 2 / 3 + 0.0005**2 / 3
    u_c = math.sqrt((G / 50) ** 2 * u_m2 + (74.4 * G / 2500) ** 2 * u_x2)
    assert r.u_k_n_per_mm == pytest.approx(u_c, rel=1e-9)
    assert math.isinf(r.nu_eff)
    assert r.to_dict()["nu_eff"] is None
    assert r.u_depth_deviation_mm > 0  # type B of both depths remains


def test_instruments_reject_negative_figures() -> None:
    with pytest.raises(ValidationError):
        Instruments(scale_resolution_kg=-0.01)
    with pytest.raises(ValidationError):
        Instruments(scale_deviation_at_kg=0)


def test_spring_rate_rejects_bad_depth_source() -> None:
    with pytest.raises(ValueError, match="depth must be one of"):
        spring_rate(load_static_csv(DATA), depth="laser")  # type: ignore[arg-type]


def test_loader_reads_any_column_order_and_blank_lines(tmp_path: Path) -> None:
    p = _write(
        tmp_path,
        "\ufeffscale_kgf, loadcell_kgf ,interferometer_depth_mm,robot_depth_mm\n"
        "74.4,74.8,50.0,50.9\n\n74.5,74.9,50.1,51.0\n",
    )
    rows = load_static_csv(p)
    assert rows.n == 2
    assert rows.robot_depth_mm.tolist() == [50.9, 51.0]
    assert rows.scale_kgf.tolist() == [74.4, 74.5]


# ---------------------------------------------------------------------------------------------
# CLI


def test_cli_json_keys_and_values() -> None:
    code, out = _run(str(DATA), "--json")
    assert code == 0, out
    d = json.loads(out)
    for key in (
        "k_n_per_mm",
        "u_k_n_per_mm",
        "U95_k_n_per_mm",
        "loadcell_gain",
        "depth_deviation_mm",
        "compliance_mm_per_kgf",
        "budget",
    ):
        assert key in d
    assert d["k_n_per_mm"] == pytest.approx(14.5984572, rel=1e-9)
    assert d["U95_k_n_per_mm"] == pytest.approx(2 * d["u_k_n_per_mm"])
    assert d["depth_source"] == "interferometer"
    assert len(d["budget"]) == 6
    assert set(d["budget"][0]) >= {
        "quantity",
        "estimate",
        "standard_uncertainty",
        "distribution",
        "sensitivity",
        "contribution_n_per_mm",
    }


def test_cli_robot_depth_and_instrument_options() -> None:
    code, out = _run(str(DATA), "--json", "--depth", "robot")
    assert code == 0, out
    d = json.loads(out)
    assert d["depth_source"] == "robot"
    assert d["k_n_per_mm"] == pytest.approx(74.406 * G / 50.862, rel=1e-9)
    code, out = _run(str(DATA), "--json", "--depth", "robot", "--robot-resolution-mm", "0.1")
    assert code == 0, out
    wider = json.loads(out)
    assert wider["u_k_n_per_mm"] > d["u_k_n_per_mm"]
    code, out = _run(str(DATA), "--json", "--scale-deviation-kg", "0")
    assert code == 0, out
    assert "δm_dev" not in [row["symbol"] for row in json.loads(out)["budget"]]
    code, out = _run(str(DATA), "--depth", "laser")
    assert code != 0 and "laser" in out


def test_cli_table_output() -> None:
    code, out = _run(str(DATA))
    assert code == 0, out
    assert "Uncertainty budget" in out
    for text in ("14.5985 N/mm", "0.00310", "0.00620", "1.00560", "+0.8620 mm", "0.01159"):
        assert text in out, text
    for text in ("δm_dev", "δx_res", "rect.", "normal", "scale deviation"):
        assert text in out, text


@pytest.mark.parametrize(
    ("content", "expected"),
    [
        (
            "robot_depth_mm,interferometer_depth_mm,scale_kg,loadcell_kgf\n1,1,1,1\n2,2,2,2\n",
            ["missing column(s): scale_kgf", "unknown column(s): 'scale_kg'"],
        ),
        (f"{HEADER}\n50.9,50.0,74.4,74.8\n", ["1 data row", "at least 2"]),
        (f"{HEADER}\n", ["0 data row"]),
        ("", ["empty file"]),
        (
            f"{HEADER}\n50.9,50.0,74.4,74.8\n50.9,50.0,abc,74.8\n",
            ["line 3", "scale_kgf", "'abc' is not a number"],
        ),
        (
            f"{HEADER}\n50.9,50.0,74.4,74.8\n50.9,,74.4,74.8\n",
            ["line 3", "interferometer_depth_mm", "is not a number"],
        ),
        (f"{HEADER}\n50.9,50.0,74.4,74.8\n50.9,nan,74.4,74.8\n", ["line 3", "not a finite"]),
        (
            f"{HEADER}\n50.9,0,74.4,74.8\n50.9,50.0,74.4,74.8\n",
            ["line 2", "interferometer_depth_mm", "depth must be > 0"],
        ),
        (
            f"{HEADER}\n50.9,50.0,74.4,74.8\n-1,50.0,74.4,74.8\n",
            ["line 3", "robot_depth_mm", "depth must be > 0"],
        ),
        (f"{HEADER}\n50.9,50.0,74.4,74.8\n50.9,50.0,74.4\n", ["line 3", "3 cell(s)"]),
    ],
)
def test_cli_errors(tmp_path: Path, content: str, expected: list[str]) -> None:
    code, out = _run(str(_write(tmp_path, content)))
    assert code == 1
    assert out.startswith("error:")
    for text in expected:
        assert text in out, (text, out)
    with pytest.raises(StaticDataError):
        load_static_csv(tmp_path / "static.csv")


def test_cli_missing_file(tmp_path: Path) -> None:
    code, out = _run(str(tmp_path / "nope.csv"))
    assert code == 1
    assert "file not found" in out and "nope.csv" in out


def test_cli_invalid_instrument_option() -> None:
    code, out = _run(str(DATA), "--scale-resolution-kg", "-1")
    assert code == 1
    assert "scale_resolution_kg" in out
