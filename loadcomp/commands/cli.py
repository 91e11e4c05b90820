"""The ``loadcomp`` command line."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from loadcomp.commands.pipeline import load_pipeline
from loadcomp.runtime.config import ConfigError, PipelineConfig

app = typer.Typer(no_args_is_help=True, add_completion=False, help=__doc__)
bench = typer.Typer(
    no_args_is_help=True, help="Benchmarks: figures, with baselines measured in the same run."
)
app.add_typer(bench, name="bench")

err_console = Console(stderr=True)


def _load(path: Path) -> PipelineConfig:
    try:
        return load_pipeline(path)
    except ConfigError as err:
        err_console.print(f"[red]invalid pipeline file[/red]\n{err}")
        raise typer.Exit(2) from None


@app.command()
def run(
    config: Annotated[Path, typer.Option("--config", "-c", help="pipeline file")] = Path(
        "pipeline.yaml"
    ),
    sim: Annotated[
        bool,
        typer.Option("--sim", help="the simulated cell (pipeline.yaml of the repo); the default"),
    ] = False,
    duration: Annotated[
        float | None,
        typer.Option(help="stop after this many seconds (default: the simulated session's length)"),
    ] = None,
    output: Annotated[
        Path | None, typer.Option("--output", "-o", help="MCAP file to write")
    ] = None,
    only: Annotated[list[str] | None, typer.Option(help="run only these services")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="no live view")] = False,
) -> None:
    """Run the cell: every service of the pipeline file as its own process; writes one recording."""
    from loadcomp.protocols.supervision import run_id_for
    from loadcomp.runtime.launcher import Launcher
    from loadcomp.sim import CellModel, cell_params

    if sim:
        config = Path(__file__).resolve().parents[2] / "pipeline.yaml"
    cfg = _load(config)
    unknown = sorted(set(only or []) - set(cfg.services))
    if unknown:
        err_console.print(
            f"[red]--only: unknown service(s) {unknown}[/red]; see `loadcomp services`"
        )
        raise typer.Exit(2)
    if output is None:
        output = cfg.recorder.directory / f"{run_id_for(time.time_ns(), cfg.cell)}.mcap"
    if duration is None and "robot_sim" in cfg.enabled_services(only):
        duration = CellModel(cell_params(cfg)).timeline_s + 1.0
    launcher = Launcher(cfg, config, output=output, only=only, quiet=quiet)
    try:
        result = launcher.run(duration)
    except RuntimeError as err:
        err_console.print(f"[red]{err}[/red]")
        raise typer.Exit(1) from None
    failed = {n: c for n, c in result.exit_codes.items() if c not in (0, None, -15)}
    err_console.print(f"recording: {result.output}")
    if failed:
        err_console.print(f"[red]services that failed: {failed}[/red] (logs in {launcher.log_dir})")
        raise typer.Exit(1)


@app.command()
def check(
    config: Annotated[Path, typer.Argument(help="pipeline file")] = Path("pipeline.yaml"),
) -> None:
    """Validate a pipeline file without starting anything."""
    cfg = _load(config)
    err_console.print(f"{config}: valid; services: {', '.join(cfg.enabled_services())}")


@app.command()
def services(
    config: Annotated[Path, typer.Option("--config", "-c", help="pipeline file")] = Path(
        "pipeline.yaml"
    ),
) -> None:
    """List the services, what each consumes and produces, and whether it is enabled."""
    from loadcomp.runtime.service_catalog import CATALOG

    cfg = _load(config)
    t = Table("service", "enabled", "inputs", "outputs", "does")
    for name, settings in cfg.services.items():
        spec = CATALOG.get(name)
        ins = ", ".join(spec.inputs) if spec else ""
        outs = ", ".join(spec.outputs) if spec else ""
        t.add_row(
            name, "yes" if settings.enabled else "no", ins, outs, spec.summary if spec else ""
        )
    out = Console() if sys.stdout.isatty() else Console(width=200)
    out.print(t)
    out.print(f"topics are under the cell prefix {cfg.cell!r} (e.g. {cfg.key('robot', 'pose')})")


@app.command()
def info(
    file: Annotated[Path, typer.Argument(help="MCAP recording")],
    as_json: Annotated[bool, typer.Option("--json", help="machine-readable output")] = False,
) -> None:
    """Summary of a recording, like `mcap info`: channels, schemas, counts, rates, duration."""
    from loadcomp.recording.mcapio import file_info

    try:
        fi = file_info(file)
    except (OSError, ValueError) as err:
        err_console.print(f"[red]{file}: {err}[/red]")
        raise typer.Exit(1) from None
    if as_json:
        doc = {
            "path": fi.path,
            "library": fi.library,
            "messages": fi.messages,
            "start_ns": fi.start_ns,
            "end_ns": fi.end_ns,
            "duration_s": fi.duration_s,
            "chunks": fi.chunks,
            "compression": fi.compression,
            "metadata": fi.metadata,
            "channels": [
                {
                    "topic": c.topic,
                    "schema": c.schema,
                    "encoding": c.encoding,
                    "count": c.count,
                    "rate_hz": c.rate_hz,
                }
                for c in fi.channels
            ],
        }
        typer.echo(json.dumps(doc, indent=2))
        return
    out = Console()
    out.print(f"library:   {fi.library}")
    out.print(f"messages:  {fi.messages}")
    out.print(f"duration:  {fi.duration_s:.3f} s")
    out.print(f"start:     {fi.start_ns / 1e9:.6f}")
    out.print(f"end:       {fi.end_ns / 1e9:.6f}")
    comp = ", ".join(f"{k}: {v}" for k, v in fi.compression.items())
    out.print(f"chunks:    {fi.chunks} ({comp})")
    t = Table("topic", "schema", "messages", "rate (Hz)", box=None)
    for c in fi.channels:
        t.add_row(c.topic, f"{c.schema} [{c.encoding}]", str(c.count), f"{c.rate_hz:.2f}")
    out.print("channels:")
    out.print(t)
    if fi.metadata:
        out.print(f"metadata:  {', '.join(fi.metadata)}")


def _register_commands() -> None:
    import importlib

    for mod in ("study", "springrate", "simcheck", "thesis", "analysis", "recording", "protocols",
                "ops"):
        try:
            module = importlib.import_module(f"loadcomp.commands.{mod}")
        except ModuleNotFoundError as err:
            if err.name == f"loadcomp.commands.{mod}":
                continue
            raise
        module.register(app, bench)


_register_commands()


def main() -> None:
    app()


if __name__ == "__main__":
    main()
    sys.exit(0)
