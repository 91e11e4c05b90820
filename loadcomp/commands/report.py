"""``loadcomp report`` (a recording's peak table) and ``loadcomp free-air-reference`` (a free-air
run's table for ``peaks.free_air_reference``); figures to stdout (``--json``), messages to stderr.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from loadcomp.processing.free_air import FreeAirReference

err = Console(stderr=True)


def report_command(
    file: Annotated[Path, typer.Argument(help="MCAP recording")],
    as_json: Annotated[bool, typer.Option("--json", help="machine-readable output")] = False,
    plot: Annotated[Path | None, typer.Option(help="write PNG figures into this directory")]
    = None,
    tolerance_kgf: Annotated[float | None, typer.Option(
        help="pass/fail limit, kgf (default: the recording's peaks.tolerance_kgf)")] = None,
    study: Annotated[bool, typer.Option(
        help="add the study's figures from the reference instruments: estimate vs "
             "accelerometer (fig. 5.3), robot vs interferometer depth (fig. 6.2); --plot "
             "always draws them")] = False,
    free_air_reference: Annotated[Path | None, typer.Option(
        "--free-air-reference", help="a recording of the same program run in free air (nothing "
        "under the tool), or its reference file (loadcomp free-air-reference): each peak less "
        "its estimator's mean deviation there (default: the reference the run had, if any)")]
    = None,
    without_free_air_reference: Annotated[bool, typer.Option(
        "--without-free-air-reference", help="the peaks as measured, without the free-air "
        "reference the run had (peaks.free_air_reference)")] = False,
) -> None:
    """Per-estimator mean peak deviation from the reference, with U95 and pass/fail."""
    from loadcomp.analysis.report import (
        FreeAirMismatch,
        plot_report,
        print_report,
        report_file,
        report_json,
    )

    for f in (file, free_air_reference):
        if f is not None and not f.exists():
            err.print(f"[red]{f}: no such file[/red]")
            raise typer.Exit(1)
    ref = None if free_air_reference is None else _free_air_reference(free_air_reference)
    try:
        rep = report_file(file, tolerance_kgf=tolerance_kgf, study=study, free_air=ref,
                          recorded_free_air=not without_free_air_reference)
    except FreeAirMismatch as e:
        hint = "" if ref is not None else " (the run's own reference; --without-free-air-" \
            "reference: the peaks as measured)"
        err.print(f"[red]{file}: {e}[/red]{hint}")
        raise typer.Exit(1) from None
    if as_json:
        typer.echo(report_json(rep))
    else:
        print_report(rep)
    if plot is not None:
        for p in plot_report(file, rep, plot):
            err.print(f"wrote {p}")


def _free_air_reference(path: Path) -> FreeAirReference:
    """The reference of ``--free-air-reference`` (exit 1 with the reason when it is not one)."""
    from loadcomp.analysis.free_air_ref import read_free_air_reference

    try:
        return read_free_air_reference(path)
    except ValueError as e:
        err.print(f"[red]{e}[/red]")
        raise typer.Exit(1) from None


def free_air_reference_command(
    file: Annotated[Path, typer.Argument(help="MCAP recording of a free-air run (nothing under "
                                              "the tool) of the test program")],
    out: Annotated[Path | None, typer.Option(
        "--out", help="write the reference file here (peaks.free_air_reference: names it)")]
    = None,
    estimator: Annotated[list[str] | None, typer.Option(
        "--estimator", "-e", help="keep only these estimators (repeat; the uncompensated force "
        "is always kept): the others stay as measured in runs that use the file")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="machine-readable output")] = False,
) -> None:
    """A free-air run's reference: per motion, each estimator's mean peak deviation and U95."""
    from loadcomp.processing.free_air import RAW, motion_label
    from loadcomp.processing.peaks import KGF_N

    if not file.exists():
        err.print(f"[red]{file}: no such file[/red]")
        raise typer.Exit(1)
    ref = _free_air_reference(file)
    if estimator:
        unknown = sorted(set(estimator) - ref.streams)
        if unknown:
            err.print(f"[red]{file} has no peaks of {', '.join(unknown)} (it has "
                      f"{', '.join(sorted(ref.streams - {RAW}))})[/red]")
            raise typer.Exit(2)
        ref = ref.only(set(estimator))
    if out is not None:
        ref.dump(out)
        err.print(f"wrote {out}")
    if as_json:
        typer.echo(json.dumps(ref.describe(), indent=2))
        return
    for m in ref.motions:
        typer.echo(f"{motion_label(m.depth_mm, m.rate_cpm)}, {m.peaks} counted peaks:")
        for k, v in m.mean_dev_n.items():
            typer.echo(f"  {'uncompensated' if k == RAW else k:>14}  {v / KGF_N:+.4f} kgf "
                       f"(U95 {m.u95_n[k] / KGF_N:.4f})")


def register(app: typer.Typer, bench: typer.Typer) -> None:
    """Add ``report`` and ``free-air-reference`` to ``app``."""
    app.command("report")(report_command)
    app.command("free-air-reference")(free_air_reference_command)
