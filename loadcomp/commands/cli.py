"""The ``loadcomp`` command line."""

from __future__ import annotations

import importlib
import json
import sys
import time
from contextlib import ExitStack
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


def _pipeline_path(config: Path | None, sim: bool, stack: ExitStack) -> Path:
    """``--config FILE``, or with ``--sim`` the default pipeline shipped with the package (the
    repo's pipeline.yaml), else ./pipeline.yaml."""
    from loadcomp.runtime.config import default_pipeline_file

    if sim and config is not None:
        err_console.print("[red]--sim and --config exclude each other[/red]")
        raise typer.Exit(2)
    if sim:
        return stack.enter_context(default_pipeline_file())
    path = config if config is not None else Path("pipeline.yaml")
    if config is None and not path.exists():
        err_console.print("[red]no pipeline.yaml here[/red]: give --config FILE, or --sim for "
                          "the simulated cell")
        raise typer.Exit(2)
    return path


def _report_files(recorded: bool, files: list[Path], log_dir: Path) -> None:
    """Name every file the run wrote (a restarted recorder continues in a new one)."""
    from loadcomp.recording.recover import MAGIC

    if not recorded:
        err_console.print("nothing recorded (no recorder among the services run)", soft_wrap=True)
        return
    if not files:
        err_console.print(f"[red]nothing recorded: the recorder opened no file[/red] (see "
                          f"{log_dir}/recorder.log)", soft_wrap=True)
        return
    for f in files:
        try:
            size = f.stat().st_size
            with open(f, "rb") as fh:
                fh.seek(max(0, size - len(MAGIC)))
                finished = fh.read() == MAGIC
        except OSError:
            err_console.print(f"recording: {f} [red](missing)[/red]", soft_wrap=True)
            continue
        note = "" if finished else f" [yellow](unfinished: `loadcomp recover {f}`)[/yellow]"
        err_console.print(f"recording: {f}{note}", soft_wrap=True, highlight=False)


@app.command()
def run(
    config: Annotated[Path | None, typer.Option(
        "--config", "-c", help="pipeline file (default: ./pipeline.yaml)")] = None,
    sim: Annotated[
        bool,
        typer.Option("--sim", help="the simulated cell: the default pipeline shipped with "
                     "loadcomp (the repo's pipeline.yaml)"),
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
    uncalibrated: Annotated[bool, typer.Option(
        "--uncalibrated", help="start a real cell whose compensator is uncalibrated (e.g. to "
        "record the static test that calibrates it); warned loudly and recorded")] = False,
    procedure: Annotated[str | None, typer.Option(
        "--procedure", help="the simulated cell runs this procedure instead of the pipeline's: "
        "calibration (loadcomp calibrate's free-air run) or a case name")] = None,
    free_air: Annotated[bool, typer.Option(
        "--free-air", help="a free-air reference run: the test program with nothing under the "
        "tool (the simulated cell's object taken away); its peaks against 0 N, not corrected by "
        "a reference (then: loadcomp free-air-reference)")] = False,
) -> None:
    """Run the cell: every service of the pipeline file as its own process; writes one recording."""
    with ExitStack() as stack:
        path = _pipeline_path(config, sim, stack)
        if procedure is not None or free_air:
            import tempfile

            from loadcomp.commands.calibrate import free_air_pipeline, procedure_pipeline

            tmp = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="loadcomp-")))
            try:
                if procedure is not None:
                    path = procedure_pipeline(path, procedure, tmp)
                if free_air:
                    path = free_air_pipeline(path, tmp)
            except ValueError as e:
                err_console.print(f"[red]{e}[/red]")
                raise typer.Exit(2) from None
        _run(path, duration, output, only, quiet, uncalibrated)


def _run(config: Path, duration: float | None, output: Path | None, only: list[str] | None,
         quiet: bool, uncalibrated: bool) -> None:
    from loadcomp.runtime.launcher import Launcher, PreflightError
    from loadcomp.runtime.runs import run_id_for
    from loadcomp.sim import CellModel, cell_params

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
    live = None
    if cfg.catalog.enabled and "recorder" in cfg.enabled_services(only):
        from loadcomp.catalog.live import LiveCatalog

        live = LiveCatalog(cfg, output)
    launcher = Launcher(cfg, config, output=output, only=only, quiet=quiet,
                        allow_uncalibrated=uncalibrated,
                        on_test_state=live.on_test_state if live is not None else None)
    try:
        result = launcher.run(duration)
    except PreflightError as err:
        err_console.print(f"[red]{err}[/red]")
        raise typer.Exit(2) from None
    except RuntimeError as err:
        err_console.print(f"[red]{err}[/red]")
        raise typer.Exit(1) from None
    failed = {n: c for n, c in result.exit_codes.items() if c not in (0, None, -15)}
    _report_files(result.recorded, result.files, launcher.log_dir)
    catalogued = True
    if live is not None:
        from loadcomp.commands.runs import catalog_after_run

        catalogued = catalog_after_run(live, err_console)
    if failed:
        err_console.print(f"[red]services that failed: {failed}[/red] (logs in {launcher.log_dir})")
        raise typer.Exit(1)
    if not catalogued:
        raise typer.Exit(1)


@app.command()
def check(
    config: Annotated[Path | None, typer.Argument(help="pipeline file (default: "
                                                  "./pipeline.yaml)")] = None,
    sim: Annotated[bool, typer.Option("--sim", help="the default (simulated) pipeline")] = False,
) -> None:
    """Validate a pipeline file without starting anything; say what `run` would refuse."""
    from loadcomp.runtime.preflight import preflight

    with ExitStack() as stack:
        path = _pipeline_path(config, sim, stack)
        cfg = _load(path)
        err_console.print(f"{path}: valid; services: {', '.join(cfg.enabled_services())}",
                          soft_wrap=True, highlight=False)
        pre = preflight(cfg, cfg.enabled_services())
        for text in pre.refusals:
            err_console.print(f"[yellow]`loadcomp run` would refuse: {text}[/yellow]")
        for text in pre.warnings:
            err_console.print(f"[yellow]warning: {text}[/yellow]")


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
    from loadcomp.recording.mcapio import RATE_MIN_MESSAGES, RATE_MIN_SPAN_S, file_info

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
                    "span_s": c.span_s,
                    **({"rate_note": c.rate_note} if c.rate_hz is None else {}),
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
        rate = "—" if c.rate_hz is None else f"{c.rate_hz:.2f}"
        t.add_row(c.topic, f"{c.schema} [{c.encoding}]", str(c.count), rate)
    out.print("channels:")
    out.print(t)
    if any(c.rate_hz is None for c in fi.channels):
        out.print(f"  —: no rate for a channel of fewer than {RATE_MIN_MESSAGES} messages or "
                  f"spanning less than {RATE_MIN_SPAN_S:g} s")
    if fi.metadata:
        out.print(f"metadata:  {', '.join(fi.metadata)}")


COMMAND_MODULES = ("study", "springrate", "simcheck", "thesis", "analysis", "report", "recording",
                   "ops", "runs", "calibrate", "diagnose")
"""Modules of loadcomp.commands whose ``register(app, bench)`` adds their commands."""


def _register_commands(modules: tuple[str, ...] = COMMAND_MODULES) -> None:
    """Import each listed module and register its commands; a missing one is an error (a
    command that vanished must not vanish from the CLI silently)."""
    for mod in modules:
        module = importlib.import_module(f"loadcomp.commands.{mod}")
        module.register(app, bench)


_register_commands()


def main() -> None:
    app()


if __name__ == "__main__":
    main()
    sys.exit(0)
