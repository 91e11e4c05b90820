"""The run catalog's commands: ``runs`` (list, ``show``, ``export``, ``report``) and ``catalog``
(``add``, ``rebuild``, ``migrate``, ``info``).

Which catalog: ``--catalog URL|FILE`` (an SQLAlchemy URL, or a path = an SQLite file), else
``catalog.url`` of ``--config`` (default ``./pipeline.yaml`` when there is one), else
``recordings/catalog.sqlite``. Times are printed in UTC (``Z``); ``--since`` takes a date or
time (local time unless it carries an offset), ``today``, ``yesterday``, a weekday
(``monday``: the last one, 00:00) or an age (``36h``, ``7d``).
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import datetime, timedelta
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.table import Table

err = Console(stderr=True, soft_wrap=True)  # messages are lines: never wrapped
runs_app = typer.Typer(no_args_is_help=False, invoke_without_command=True,
                       help="The run catalog: list runs, show one, export, HTML report.")
catalog_app = typer.Typer(no_args_is_help=True,
                          help="Fill and maintain the run catalog (add, rebuild, migrate).")

CatalogOpt = Annotated[str | None, typer.Option(
    "--catalog", help="catalog: SQLAlchemy URL or SQLite file (default: from the pipeline)")]
ConfigOpt = Annotated[Path | None, typer.Option(
    "--config", "-c", help="pipeline file whose catalog.* to use (default: ./pipeline.yaml)")]
SinceOpt = Annotated[str | None, typer.Option(
    help="runs started at or after: 2026-12-14, 2026-12-14T08:00, today, monday, 7d")]
WEEKDAYS = ("monday", "tuesday", "wednesday", "thursday", "friday", "saturday", "sunday")


# --------------------------------------------------------------------------- pure helpers
def parse_when(text: str, now: datetime) -> int:
    """Epoch ns of a ``--since`` value (module docstring); ``now`` is local and aware.
    ValueError with the accepted forms otherwise."""
    t = text.strip().lower()
    midnight = now.replace(hour=0, minute=0, second=0, microsecond=0)
    when: datetime | None = None
    if t == "today":
        when = midnight
    elif t == "yesterday":
        when = midnight - timedelta(days=1)
    elif t in WEEKDAYS:
        when = midnight - timedelta(days=(now.weekday() - WEEKDAYS.index(t)) % 7)
    elif m := re.fullmatch(r"(\d+(?:\.\d+)?)\s*([hd])", t):
        hours = float(m[1]) * (24 if m[2] == "d" else 1)
        when = now - timedelta(hours=hours)
    else:
        try:
            when = datetime.fromisoformat(text.strip())
        except ValueError:
            raise ValueError(f"not a date or time: {text!r} (e.g. 2026-12-14, "
                             "2026-12-14T08:00, today, yesterday, monday, 36h, 7d)") from None
        if when.tzinfo is None:
            when = when.replace(tzinfo=now.tzinfo)
    return int(when.timestamp() * 1e9)


def _local_now() -> datetime:
    return datetime.now().astimezone()


def _out() -> Console:
    """Standard output; tables keep their columns when piped to a file."""
    c = Console()
    return c if c.is_terminal else Console(width=200, soft_wrap=True)


def _fmt(v: float | None, spec: str) -> str:
    return "—" if v is None else format(v, spec)


def verdict_text(v: bool | None, rich: bool = True) -> str:
    if v is None:
        return "—"
    if not rich:
        return "pass" if v else "FAIL"
    return "[green]pass[/green]" if v else "[red]FAIL[/red]"


def procedure_text(steps: list[dict[str, Any]]) -> str:
    """``50 mm · 100 cpm · 60×`` per step, ``; `` between steps."""
    return "; ".join(f"{s['depth_mm']:g} mm · {s['rate_cpm']:g} cpm · {s['count']}×"
                     for s in steps) or "—"


# --------------------------------------------------------------------------- opening
def _open_from(catalog: str | None, config: Path | None, create: bool) -> Any:
    from loadcomp.catalog import Catalog, catalog_url
    from loadcomp.runtime.config import ConfigError, PipelineConfig, load_config

    try:
        if config is not None:
            cfg = load_config(config)
        elif Path("pipeline.yaml").exists():
            cfg = load_config("pipeline.yaml")
        else:
            cfg = PipelineConfig.model_validate({})
    except ConfigError as e:
        err.print(f"[red]invalid pipeline file[/red]\n{e}")
        raise typer.Exit(2) from None
    return Catalog.open(catalog_url(cfg, catalog), create=create)


@contextmanager
def opened(ctx: typer.Context | None, catalog: str | None, config: Path | None, *,
           create: bool = False) -> Iterator[Any]:
    """The catalog (options of the subcommand, else of ``runs`` itself); a clear error and
    exit 1 when it cannot be opened or needs migrating. ``create``: make a new one if there
    is none (the commands that add)."""
    from loadcomp.catalog import CatalogError

    parent = (ctx.obj or {}) if ctx is not None else {}
    catalog = catalog or parent.get("catalog")
    config = config or parent.get("config")
    try:
        cat = _open_from(catalog, config, create)
    except CatalogError as e:
        err.print(f"[red]{e}[/red]")
        raise typer.Exit(1) from None
    try:
        yield cat
    except CatalogError as e:
        err.print(f"[red]{e}[/red]")
        raise typer.Exit(1) from None
    finally:
        cat.close()


def _since(since: str | None) -> int | None:
    if since is None:
        return None
    try:
        return parse_when(since, _local_now())
    except ValueError as e:
        err.print(f"[red]--since: {e}[/red]")
        raise typer.Exit(2) from None


# --------------------------------------------------------------------------- runs
@runs_app.callback()
def runs_list(
    ctx: typer.Context,
    since: SinceOpt = None,
    cell: Annotated[str | None, typer.Option(help="only this cell")] = None,
    test_object: Annotated[str | None, typer.Option("--object", help="only this test object, "
                                                    "e.g. TA22")] = None,
    rate: Annotated[float | None, typer.Option(help="only runs with a step at this rate, "
                                               "cpm")] = None,
    depth: Annotated[float | None, typer.Option(help="only runs with a step at this depth, "
                                                "mm")] = None,
    failed: Annotated[bool, typer.Option("--failed", help="only runs that failed")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="machine-readable output")] = False,
    catalog: CatalogOpt = None,
    config: ConfigOpt = None,
) -> None:
    """The catalogued runs, oldest first (`loadcomp runs show RUN` for one)."""
    ctx.obj = {"catalog": catalog, "config": config}
    if ctx.invoked_subcommand is not None:
        return
    from loadcomp.catalog import RunFilter

    flt = RunFilter(since_ns=_since(since), cell=cell, test_object=test_object, failed=failed,
                    rate_cpm=rate, depth_mm=depth)
    with opened(None, catalog, config) as cat:
        rows = cat.runs(flt)
    if as_json:
        typer.echo(json.dumps(rows, indent=2))
        return
    out = _out()
    t = Table("id", "run", "cell", "start (UTC)", "object", "procedure", "results (kgf ± U95)",
              "verdict", "recording", title=f"{len(rows)} run(s)")
    for r in rows:
        res = ", ".join(
            f"{name} {_fmt(s['mean_dev_kgf'], '+.3f')} ± {_fmt(s['u95_kgf'], '.3f')} "
            f"{verdict_text(s['pass'])}" for name, s in r["report"]["estimators"].items())
        rec = r["recording"]["name"] + (" [yellow](damaged)[/yellow]"
                                        if r["recording"]["damaged"] else "")
        t.add_row(f"#{r['id']}", r["run_id"], r["cell"], (r["start"] or "").replace("T", " "),
                  r["test_object"] or "—", procedure_text(r["procedure"]), res or "—",
                  verdict_text(r["passed"]), rec)
    out.print(t)


@runs_app.command("show")
def runs_show(
    ctx: typer.Context,
    run: Annotated[str, typer.Argument(help="run id (or a unique prefix), or catalog id #N")],
    as_json: Annotated[bool, typer.Option("--json", help="machine-readable output")] = False,
    catalog: CatalogOpt = None,
    config: ConfigOpt = None,
) -> None:
    """One run: procedure, calibration, per step and stream the table, recording."""
    with opened(ctx, catalog, config) as cat:
        d = cat.detail(cat.find(run))
    if as_json:
        typer.echo(json.dumps(d, indent=2))
        return
    print_detail(d, _out())


def print_detail(d: dict[str, Any], out: Console) -> None:
    out.print(f"[bold]run {d['run_id']}[/bold] (catalog #{d['id']})  {verdict_text(d['passed'])}")
    out.print(f"cell {d['cell']} · object {d['test_object'] or '—'} · {d['start']} → "
              f"{d['end'] or '—'}{'' if d['ended'] else ' (end not recorded)'} · {d['origin']}")
    cal = d["calibration"]
    if cal is not None:
        out.print(f"calibration: {cal['provenance']} (hash {cal['sha256'][:12]})"
                  + (f", file {cal['file']} sha256 {cal['file_sha256']}" if cal["file"] else ""))
    out.print("estimators: " + (", ".join(e["name"] for e in d["estimators"]) or "—")
              + f" · software {d['software_version']}")
    scopes = [(f"step {s['step']}: {s['depth_mm']:g} mm, {s['rate_cpm']:g} cpm, "
               f"{s['count']} compressions", s["results"]) for s in d["procedure"]]
    if len(d["procedure"]) != 1:
        scopes.append(("whole run", d["results"]))
    for title, results in scopes:
        t = Table("stream", "n", "mean dev N", "mean dev kgf", "mean dev %", "U95 kgf",
                  "max |dev| kgf", "excluded", "pass", title=title)
        for r in results:
            why = ", ".join(f"{k} {v}" for k, v in (r["excluded_reasons"] or {}).items())
            t.add_row(r["stream"], str(r["n"]), _fmt(r["mean_dev_n"], "+.3f"),
                      _fmt(r["mean_dev_kgf"], "+.4f"), _fmt(r["mean_dev_pct"], "+.3f"),
                      _fmt(r["u95_kgf"], ".4f"), _fmt(r["max_abs_dev_kgf"], ".4f"),
                      f"{r['excluded']}" + (f" ({why})" if why else ""),
                      verdict_text(r["pass"]))
        out.print(t)
    rec = d["recording"]
    out.print(f"recording: {rec['path']} ({rec['size_bytes']} bytes) sha256 {rec['sha256']}")
    if rec["damaged"] and rec.get("recover"):
        for line in rec["recover"].get("lines", [rec["recover"].get("error", "")]):
            out.print(f"  [yellow]recover:[/yellow] {line}")


def _selected(cat: Any, runs: list[str] | None, since: str | None) -> list[int]:
    from loadcomp.catalog import RunFilter

    pks = [cat.find(r) for r in runs or []]
    if since is not None:
        pks += [r["id"] for r in cat.runs(RunFilter(since_ns=_since(since)))]
    return list(dict.fromkeys(pks))


@runs_app.command("export")
def runs_export(
    ctx: typer.Context,
    runs: Annotated[list[str] | None, typer.Argument(help="run ids or catalog ids")] = None,
    since: SinceOpt = None,
    csv_out: Annotated[Path | None, typer.Option("--csv", help="CSV file to write")] = None,
    parquet_out: Annotated[Path | None, typer.Option("--parquet", help="Parquet file")] = None,
    catalog: CatalogOpt = None,
    config: ConfigOpt = None,
) -> None:
    """One row per compression (OUT) and a per-run summary (OUT's stem + .summary)."""
    from loadcomp.catalog.export import export

    if (csv_out is None) == (parquet_out is None):
        err.print("[red]give exactly one of --csv OUT or --parquet OUT[/red]")
        raise typer.Exit(2)
    if not runs and since is None:
        err.print("[red]give the runs (RUN…) or --since DATE[/red]")
        raise typer.Exit(2)
    with opened(ctx, catalog, config) as cat:
        pks = _selected(cat, runs, since)
        out = csv_out or parquet_out
        assert out is not None
        a, b = export(cat, pks, out, "csv" if csv_out is not None else "parquet")
    err.print(f"{len(pks)} run(s): compressions → {a}, summary → {b}")


@runs_app.command("report")
def runs_report(
    ctx: typer.Context,
    run: Annotated[str, typer.Argument(help="run id (or a unique prefix), or catalog id #N")],
    html: Annotated[Path, typer.Option("--html", help="HTML file to write")],
    catalog: CatalogOpt = None,
    config: ConfigOpt = None,
) -> None:
    """One self-contained HTML page of a run (no network needed to open it)."""
    from loadcomp.catalog.html import write_report

    with opened(ctx, catalog, config) as cat:
        pk = cat.find(run)
        out = write_report(cat.detail(pk), cat.peaks([pk]), html)
    err.print(f"wrote {out}")


# --------------------------------------------------------------------------- catalog
def print_added(results: list[Any], console: Console) -> None:
    for r in results:
        what = "added" if r.added else "known"
        runs = ", ".join(r.runs) or "no run"
        dmg = " [yellow](damaged: read through recover)[/yellow]" if r.damaged else ""
        console.print(f"{what}: {r.path} → {runs}{dmg}")
        for n in r.notes:
            if not n.startswith("damaged"):
                console.print(f"  {n}")


@catalog_app.command("add")
def catalog_add(
    files: Annotated[list[Path], typer.Argument(help="MCAP recordings")],
    catalog: CatalogOpt = None,
    config: ConfigOpt = None,
) -> None:
    """Catalogue recordings (adding one twice changes nothing)."""
    bad = 0
    with opened(None, catalog, config, create=True) as cat:
        for f in files:
            try:
                print_added([cat.add_file(f)], err)
            except OSError as e:
                err.print(f"[red]{f}: {e.strerror or e}[/red]")
                bad += 1
    if bad:
        raise typer.Exit(1)


def recordings_in(directory: Path) -> list[Path]:
    """Every ``*.mcap`` under ``directory``, without the ``X.recovered.mcap`` of an ``X.mcap``
    that is there too (the original is catalogued with what recover said)."""
    out = []
    for p in sorted(directory.rglob("*.mcap")):
        if p.name.endswith(".recovered.mcap"):
            orig = p.with_name(p.name[: -len(".recovered.mcap")] + ".mcap")
            if orig.exists():
                continue
        out.append(p)
    return out


@catalog_app.command("rebuild")
def catalog_rebuild(
    directory: Annotated[Path, typer.Argument(help="folder of recordings (searched recursively)")],
    catalog: CatalogOpt = None,
    config: ConfigOpt = None,
) -> None:
    """Catalogue every recording of a folder; known ones get their current path."""
    if not directory.is_dir():
        err.print(f"[red]{directory}: not a folder[/red]")
        raise typer.Exit(2)
    from loadcomp.catalog.extract import file_digest

    added = known = moved = bad = 0
    with opened(None, catalog, config, create=True) as cat:
        for f in recordings_in(directory):
            try:
                rec = cat.known(file_digest(f)[0])
                if rec is not None:
                    known += 1
                    if rec.path != str(f.resolve()) and not Path(rec.path).exists():
                        cat.set_path(rec.id, str(f.resolve()))
                        moved += 1
                    continue
                r = cat.add_file(f)
                added += r.added
                print_added([r], err)
            except OSError as e:
                err.print(f"[red]{f}: {e.strerror or e}[/red]")
                bad += 1
    err.print(f"{directory}: {added} added, {known} already catalogued ({moved} moved), "
              f"{bad} unreadable")
    if bad:
        raise typer.Exit(1)


@catalog_app.command("migrate")
def catalog_migrate(
    catalog: CatalogOpt = None,
    config: ConfigOpt = None,
    revision: Annotated[str, typer.Option(help="target schema revision")] = "head",
) -> None:
    """Upgrade the catalog's schema to this loadcomp's (Alembic)."""
    from loadcomp.catalog.db import CatalogError, display_url, make_engine, migrate
    from loadcomp.catalog.db import catalog_url as url_of
    from loadcomp.runtime.config import PipelineConfig, load_config

    cfg = (load_config(config) if config is not None else
           load_config("pipeline.yaml") if Path("pipeline.yaml").exists()
           else PipelineConfig.model_validate({}))
    try:
        engine = make_engine(url_of(cfg, catalog))
        before, after = migrate(engine, revision)
    except CatalogError as e:
        err.print(f"[red]{e}[/red]")
        raise typer.Exit(1) from None
    where = display_url(engine.url)
    engine.dispose()
    if before == after:
        err.print(f"{where}: already at schema revision {after}")
    else:
        err.print(f"{where}: schema revision {before or '(new)'} → {after}")


@catalog_app.command("info")
def catalog_info(catalog: CatalogOpt = None, config: ConfigOpt = None) -> None:
    """Where the catalog is, its schema revision and how much it holds."""
    from loadcomp.catalog.db import display_url, schema_state

    with opened(None, catalog, config) as cat:
        st = schema_state(cat.engine)
        counts = cat.counts()
        where = display_url(cat.engine.url)
    typer.echo(json.dumps({"url": where, "revision": st.current, "head": st.head, **counts},
                          indent=2))


# --------------------------------------------------------------------------- loadcomp run
def catalog_after_run(live: Any, console: Console) -> bool:
    """``loadcomp run``'s last step: add what is left and say what went in; False on error."""
    from loadcomp.catalog import display_url
    from loadcomp.catalog.db import catalog_url

    results = live.finish()
    where = display_url(catalog_url(live.cfg, live.catalog))
    for r in results:
        console.print(f"catalog ({where}): {'added' if r.added else 'known'} "
                      f"{', '.join(r.runs) or 'no run'} ← {Path(r.path).name}"
                      + (" (damaged: read through recover)" if r.damaged else ""),
                      soft_wrap=True)
    for e in live.errors:
        console.print(f"[red]catalog: {e}[/red]; add it later with `loadcomp catalog add`",
                      soft_wrap=True)
    return not live.errors


def bench_catalog_command(
    file: Annotated[Path | None, typer.Option(help="recording to add (default: a simulated "
                                              "session of the repo pipeline)")] = None,
    catalog: Annotated[str | None, typer.Option(
        "--catalog", help="an EMPTY database to fill (default: a temporary SQLite file)")] = None,
    runs: Annotated[int, typer.Option(help="runs in the full catalog")] = 500,
    repeat: Annotated[int, typer.Option(help="trials per figure (median)")] = 3,
    as_json: Annotated[bool, typer.Option("--json", help="machine-readable output")] = False,
) -> None:
    """What the catalog adds to a run, and how fast a full one answers."""
    from loadcomp.catalog.bench import bench_catalog
    from loadcomp.catalog.db import catalog_url as url_of
    from loadcomp.runtime.config import PipelineConfig

    url = None if catalog is None else url_of(PipelineConfig.model_validate({}), catalog)
    try:
        r = bench_catalog(file=file, url=url, runs=runs, repeat=repeat)
    except ValueError as e:
        err.print(f"[red]{e}[/red]")
        raise typer.Exit(2) from None
    if as_json:
        typer.echo(json.dumps(r, indent=2))
        return
    t = Table("figure", "value", title=f"catalog bench ({r['backend']}, {r['runs']} runs)")
    t.add_row("recording", f"{r['file']} ({r['file_bytes'] / 1e6:.1f} MB)")
    for k, v in r["per_run"].items():
        t.add_row(f"per run: {k.removesuffix('_s')}", f"{v * 1e3:.1f} ms")
    t.add_row("fill", f"{r['fill_s']:.1f} s ({r['fill_per_run_ms']:.1f} ms per run)")
    for k, v in r["queries"].items():
        t.add_row(f"query: {k.removesuffix('_s')}", f"{v * 1e3:.1f} ms")
    t.add_row("rows", ", ".join(f"{k} {v}" for k, v in r["rows"].items()))
    if r["sqlite_bytes"]:
        t.add_row("SQLite file", f"{r['sqlite_bytes'] / 1e6:.1f} MB")
    _out().print(t)


def register(app: typer.Typer, bench: typer.Typer) -> None:
    app.add_typer(runs_app, name="runs")
    app.add_typer(catalog_app, name="catalog")
    bench.command("catalog")(bench_catalog_command)
