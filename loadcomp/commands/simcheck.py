"""``loadcomp sim-check [--json]``: the simulated cell's fidelity figures beside their targets.

Simulates the lab's validation cases and static tests with the model defaults (see
:mod:`loadcomp.analysis.simcheck`) and prints a table; ``--json`` prints one JSON object instead.
Exit
code 0 when every target holds, 1 otherwise.
"""

from __future__ import annotations

import json
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table


def _fmt(v: float, unit: str) -> str:
    if unit == "bool":
        return "yes" if v else "no"
    if unit == "":
        return f"{v:.3g}" if v != int(v) else f"{int(v)}"
    return f"{v:.3f} {unit}" if abs(v) < 10 else f"{v:.1f} {unit}"


def sim_check(
    as_json: Annotated[bool, typer.Option("--json", help="machine-readable output")] = False,
    seed: Annotated[int, typer.Option(help="seed of the simulated noise")] = 0,
) -> None:
    """Check the simulated cell against the figures measured on the real cell."""
    from loadcomp.analysis.simcheck import run_simcheck
    from loadcomp.sim import CellParams

    rep = run_simcheck(CellParams(seed=seed))
    if as_json:
        typer.echo(json.dumps(rep.to_dict(), indent=2))
    else:
        table = Table(title="Simulated cell vs real-cell figures")
        table.add_column("figure")
        table.add_column("sim", justify="right")
        table.add_column("target", justify="right")
        table.add_column("", justify="center")
        for f in rep.figures:
            mark = "–" if f.ok is None else ("[green]ok[/]" if f.ok else "[red]FAIL[/]")
            table.add_row(f.name, _fmt(f.value, f.unit), f.target, mark)
        console = Console()
        console.print(table)
        console.print("all targets hold" if rep.ok else "[red]some targets miss[/]")
    raise typer.Exit(0 if rep.ok else 1)


def register(app: typer.Typer, bench: typer.Typer) -> None:
    """Add ``sim-check`` to ``app`` (``bench`` unused)."""
    del bench
    app.command("sim-check")(sim_check)
