"""``loadcomp thesis-check [--json]`` and ``loadcomp campaign --method thesis``.

The simulated cell run the study's way (:mod:`loadcomp.analysis.thesis`): each of the study's
findings beside our figure (``thesis-check``; exit code 0 when every one holds, 1 otherwise),
or the study's campaign rows (``campaign --method thesis``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.table import Table

from loadcomp.runtime.config import PipelineConfig

err = Console(stderr=True)


def _progress() -> Any:
    from rich.progress import BarColumn, Progress, TaskProgressColumn, TextColumn

    return Progress(TextColumn("{task.description}"), BarColumn(), TaskProgressColumn(),
                    console=err, transient=True)


def _run(fn: Any, **kw: Any) -> Any:
    with _progress() as prog:
        task = prog.add_task("cases", total=1)

        def cb(stage: str, done: int, total: int) -> None:
            prog.update(task, description=stage, completed=done, total=max(total, 1))

        return fn(progress=cb, **kw)


def thesis_campaign(cfg: PipelineConfig, cases: list[str] | None, seed: int, jobs: int,
                    as_json: bool) -> None:
    """``campaign --method thesis``: rows (JSON) or a table."""
    from loadcomp.analysis.thesis import run_thesis_campaign

    try:
        rows = _run(run_thesis_campaign, cfg=cfg, cases=cases, seed=seed, jobs=jobs)
    except ValueError as e:
        err.print(f"[red]{e}[/red]")
        raise typer.Exit(2) from None
    if as_json:
        typer.echo(json.dumps(rows, indent=1))
        return
    tol = cfg.peaks.tolerance_kgf
    t = Table(title="The study's method on the simulated cell: mean peak deviation, kgf "
                    "(% of reference) — reference: spring rate × interferometer depth",
              caption=f"✓: |mean| ≤ {tol:g} kgf; free air: force at the bottom, reference 0 N")
    names = list(dict.fromkeys(r["estimator"] for r in rows))
    t.add_column("case")
    for n in names:
        t.add_column("uncompensated" if n == "none" else n, justify="right")
    for case in dict.fromkeys(r["case"] for r in rows):
        by = {r["estimator"]: r for r in rows if r["case"] == case}
        cells = []
        for n in names:
            r = by.get(n)
            if r is None or r["mean_dev_kgf"] is None:
                cells.append("—")
                continue
            pct = "" if r["mean_dev_pct"] is None else f" {r['mean_dev_pct']:+.2f}%"
            mark = "[green]✓[/green]" if abs(r["mean_dev_kgf"]) <= tol else "[red]✗[/red]"
            cells.append(f"{r['mean_dev_kgf']:+.3f}{pct} {mark}")
        t.add_row(case, *cells)
    Console(width=max(Console().width, 160)).print(t)


def thesis_check_command(
    as_json: Annotated[bool, typer.Option("--json", help="machine-readable output")] = False,
    jobs: Annotated[int, typer.Option(help="worker processes")] = 2,
    seed: Annotated[int, typer.Option(help="seed of the first case (+1 per case)")] = 1,
    config: Annotated[Path | None, typer.Option("--config", "-c", help="pipeline file "
                                                "(default: the built-in simulated cell)")]
    = None,
) -> None:
    """Run the simulated cell the study's way and check each of the study's findings."""
    from loadcomp.analysis.findings import thesis_check
    from loadcomp.commands.pipeline import load_pipeline
    from loadcomp.runtime.config import ConfigError

    try:
        cfg = load_pipeline(config) if config is not None else PipelineConfig.model_validate({})
    except ConfigError as e:
        err.print(f"[red]invalid pipeline file[/red]\n{e}")
        raise typer.Exit(2) from None
    rep = _run(thesis_check, cfg=cfg, jobs=jobs, seed=seed)
    if as_json:
        typer.echo(json.dumps(rep.to_dict(), indent=2))
    else:
        t = Table(title="The study's findings beside the simulated cell run the study's way")
        t.add_column("finding")
        t.add_column("study", justify="right")
        t.add_column("simulated cell", justify="right")
        t.add_column("", justify="center")
        for f in rep.findings:
            t.add_row(f.name, f.thesis, str(f.value), "[green]ok[/]" if f.ok else "[red]FAIL[/]")
        con = Console(width=max(Console().width, 160))
        con.print(t)
        con.print("every finding holds" if rep.ok else "[red]some findings miss[/]")
    raise typer.Exit(0 if rep.ok else 1)


def register(app: typer.Typer, bench: typer.Typer) -> None:
    """Add ``thesis-check`` to ``app`` (``bench`` unused)."""
    del bench
    app.command("thesis-check")(thesis_check_command)
