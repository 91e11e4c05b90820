"""``loadcomp spring-rate FILE.csv``: evaluate a static spring-rate test (see
loadcomp.processing.static_test).

Prints the GUM uncertainty budget of the spring rate like a calibration certificate, then the
load-cell gain against the scale and the robot's static depth deviation and compliance; with
``--json`` the same as one JSON object on stdout. Errors go to stderr with exit code 1.
"""

from __future__ import annotations

import json
import math
from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer
from pydantic import ValidationError
from rich import box
from rich.console import Console
from rich.table import Table

from loadcomp.processing.static_data import load_static_csv
from loadcomp.processing.static_test import (
    Instruments,
    SpringRateResult,
    StaticDataError,
    spring_rate,
)


class DepthChoice(StrEnum):
    """Which depth the spring rate is computed from."""

    interferometer = "interferometer"
    robot = "robot"


_DEFAULTS = Instruments()


def _g(v: float, digits: int = 4) -> str:
    """Number with ``digits`` significant digits (plain notation where reasonable)."""
    if v == 0:
        return "0"
    if not math.isfinite(v):
        return "∞" if v > 0 else str(v)
    exp = math.floor(math.log10(abs(v)))
    if -4 <= exp < 6:
        decimals = max(digits - 1 - exp, 0)
        return f"{v:.{decimals}f}"
    return f"{v:.{digits - 1}e}"


def _print_report(result: SpringRateResult, source: str) -> None:
    console = Console()
    wide = console.width >= 110  # else the quantities go to a legend under the table
    inst = result.instruments
    table = Table(
        title=f"Uncertainty budget of the spring rate k = m·g/x ({result.depth_source} depth)",
        caption=(
            f"{source}; n = {result.n}; g = {result.g_m_s2:g} m/s²; cᵢ = ∂k/∂Xᵢ in N/mm per "
            "unit of xᵢ; uᵢ(k) = |cᵢ|·u(xᵢ); rectangular: u = a/√3; "
            f"scale deviation {inst.scale_deviation_kg:g} kg at "
            f"{inst.scale_deviation_at_kg:g} kg, scaled ∝ load"
        ),
        box=box.SIMPLE_HEAD,
    )
    table.add_column("Xᵢ", no_wrap=True)
    if wide:
        table.add_column("Quantity")
    table.add_column("Estimate xᵢ", justify="right", no_wrap=True)
    table.add_column("u(xᵢ)", justify="right", no_wrap=True)
    table.add_column("Distribution", no_wrap=True)
    table.add_column("cᵢ", justify="right", no_wrap=True)
    table.add_column("uᵢ(k) N/mm", justify="right", no_wrap=True)
    for row in result.budget:
        if row.type == "A":
            dist = f"normal ν={row.dof}"
        else:
            dist = f"rect. a={_g(row.half_width or 0.0, 3)}"
        cells = [
            row.symbol,
            row.quantity,
            f"{_g(row.estimate, 6)} {row.unit}",
            _g(row.standard_uncertainty, 3),
            dist,
            _g(row.sensitivity, 4),
            _g(row.contribution_n_per_mm, 3),
        ]
        table.add_row(*(cells if wide else cells[:1] + cells[2:]))
    table.add_section()
    cells = [
        "k",
        "spring rate",
        f"{result.k_n_per_mm:.4f} N/mm",
        "",
        f"ν_eff={_g(result.nu_eff, 3)}",
        "u_c =",
        _g(result.u_k_n_per_mm, 3),
    ]
    table.add_row(*(cells if wide else cells[:1] + cells[2:]))
    console.print(table)
    if not wide:  # rich measures the combining macron of m̄ correctly, str.ljust does not
        legend = Table.grid(padding=(0, 2))
        for row in result.budget:
            legend.add_row(f"  {row.symbol}", row.quantity)
        console.print(legend)
    console.print()

    rel = result.U95_k_n_per_mm / result.k_n_per_mm * 100
    summary = Table.grid(padding=(0, 2))
    summary.add_column()
    summary.add_column(justify="right", no_wrap=True)
    summary.add_column()
    summary.add_row(
        "Spring rate k", f"{result.k_n_per_mm:.4f} N/mm", f"{result.depth_source} depth"
    )
    summary.add_row("Combined std. uncertainty u_c", f"{_g(result.u_k_n_per_mm, 3)} N/mm", "")
    summary.add_row(
        f"Expanded uncertainty U (k = {result.coverage_factor:g})",
        f"{_g(result.U95_k_n_per_mm, 3)} N/mm",
        f"{rel:.3f} % of k",
    )
    summary.add_row(
        "Load-cell gain (load cell / scale)",
        f"{result.loadcell_gain:.5f}",
        f"u = {_g(result.u_loadcell_gain, 2)} ({(result.loadcell_gain - 1) * 100:+.3f} %)",
    )
    summary.add_row(
        "Robot depth deviation (robot − interf.)",
        f"{result.depth_deviation_mm:+.4f} mm",
        f"u = {_g(result.u_depth_deviation_mm, 2)} mm",
    )
    summary.add_row(
        "Robot compliance (deviation / scale)",
        f"{result.compliance_mm_per_kgf:.5f} mm/kgf",
        f"u = {_g(result.u_compliance_mm_per_kgf, 2)} mm/kgf",
    )
    console.print(summary)
    console.print()
    console.print(
        f"Means: robot {result.mean_robot_depth_mm:.4f} mm, interferometer "
        f"{result.mean_interferometer_depth_mm:.4f} mm, scale {result.mean_scale_kgf:.3f} kgf, "
        f"load cell {result.mean_loadcell_kgf:.3f} kgf. Covariance of m̄ and x̄ neglected in u_c "
        f"(r = {_g(result.r_mass_depth, 3)}; conservative for r > 0)."
    )


def spring_rate_command(
    file: Annotated[
        Path, typer.Argument(metavar="FILE.csv", help="static-test CSV, one row per repetition")
    ],
    depth: Annotated[
        DepthChoice, typer.Option(help="depth used for k (robot includes its compliance)")
    ] = DepthChoice.interferometer,
    as_json: Annotated[bool, typer.Option("--json", help="print one JSON object")] = False,
    scale_resolution_kg: Annotated[
        float, typer.Option(help="scale resolution, kg")
    ] = _DEFAULTS.scale_resolution_kg,
    scale_deviation_kg: Annotated[
        float, typer.Option(help="scale deviation (half-width) at --scale-deviation-at-kg, kg")
    ] = _DEFAULTS.scale_deviation_kg,
    scale_deviation_at_kg: Annotated[
        float, typer.Option(help="load of the certified scale deviation, kg (scaled ∝ load)")
    ] = _DEFAULTS.scale_deviation_at_kg,
    interferometer_ppm: Annotated[
        float, typer.Option(help="interferometer deviation (half-width), ppm of reading")
    ] = _DEFAULTS.interferometer_deviation_ppm,
    interferometer_resolution_mm: Annotated[
        float, typer.Option(help="interferometer resolution, mm")
    ] = _DEFAULTS.interferometer_resolution_mm,
    robot_resolution_mm: Annotated[
        float, typer.Option(help="robot depth resolution, mm")
    ] = _DEFAULTS.robot_resolution_mm,
    robot_deviation_mm: Annotated[
        float, typer.Option(help="robot depth deviation (half-width), mm")
    ] = _DEFAULTS.robot_deviation_mm,
) -> None:
    """Spring rate (N/mm) with its GUM uncertainty budget, load-cell gain and robot compliance."""
    try:
        instruments = Instruments(
            scale_resolution_kg=scale_resolution_kg,
            scale_deviation_kg=scale_deviation_kg,
            scale_deviation_at_kg=scale_deviation_at_kg,
            interferometer_deviation_ppm=interferometer_ppm,
            interferometer_resolution_mm=interferometer_resolution_mm,
            robot_resolution_mm=robot_resolution_mm,
            robot_deviation_mm=robot_deviation_mm,
        )
    except ValidationError as exc:
        problems = "; ".join(
            f"{'.'.join(str(p) for p in e['loc'])}: {e['msg']}" for e in exc.errors()
        )
        typer.echo(f"error: invalid instrument figures: {problems}", err=True)
        raise typer.Exit(1) from None
    try:
        rows = load_static_csv(file)
        result = spring_rate(rows, depth=depth.value, instruments=instruments)
    except StaticDataError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(1) from None
    if as_json:
        typer.echo(json.dumps(result.to_dict(), indent=2, ensure_ascii=False))
    else:
        _print_report(result, str(file))


def register(app: typer.Typer, bench: typer.Typer) -> None:
    """Add ``spring-rate`` to ``app`` (``bench`` is accepted for the common signature, unused)."""
    del bench
    app.command("spring-rate")(spring_rate_command)
