"""``loadcomp study`` (simulation study of the estimators) and ``loadcomp bench estimators``.

``study`` runs every (depth, rate, SNR) case of the published study through every estimator and
prints RMSE (raw, as published, and delay-matched) and the deviation at the acceleration peaks
with its 95 % CI; ``--json`` prints the rows as a JSON list on stdout, ``--plot DIR`` writes PNG
figures. ``bench estimators`` times streaming updates and batch runs against filterpy and a
per-sample numpy.linalg.solve FCFE, measured in the same run. Progress goes to stderr.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer
from rich.console import Console
from rich.table import Table

if TYPE_CHECKING:
    from loadcomp.analysis.bench_estimators import BenchResult
    from loadcomp.analysis.study import StudyRow

err_console = Console(stderr=True)


def parse_param(spec: str) -> tuple[str, str, float | int | bool | str]:
    """``NAME.KEY=VALUE`` → (NAME, KEY, VALUE), VALUE as int, float, bool or str."""
    head, sep, raw = spec.partition("=")
    name, dot, key = head.partition(".")
    if not sep or not dot or not name or not key:
        raise typer.BadParameter(f"{spec!r}: expected ESTIMATOR.PARAM=VALUE, e.g. savgol.window=31")
    value: float | int | bool | str
    low = raw.strip().lower()
    if low in ("true", "false"):
        value = low == "true"
    else:
        try:
            value = int(raw)
        except ValueError:
            try:
                value = float(raw)
            except ValueError:
                value = raw
    return name, key, value


def _fmt(v: float, digits: int = 1) -> str:
    if v is None or not math.isfinite(v):
        return "–"
    if abs(v) < 0.5 * 10.0**-digits:
        v = 0.0  # no "-0.00"
    return f"{v:,.{digits}f}"


def _out_console() -> Console:
    """stdout console; at least 120 columns wide when not a terminal (piped to a file)."""
    console = Console()
    if not console.is_terminal and console.width < 120:
        console = Console(width=120)
    return console


def _study_table(rows: list[StudyRow]) -> Table:
    table = Table(
        title="Acceleration estimators: simulation study (errors in mm/s²)",
        caption=(
            "RMSE raw: â(k) vs a(t_k) (as published); matched: vs a(t_k − delay·Ts). "
            "Peak dev: mean of (max â near each bottom − analytical peak) ± 95 % CI. "
            "Bold: best causal of the case. † non-causal (offline only)."
        ),
        header_style="bold",
    )
    for col in (
        "depth mm",
        "rate cpm",
        "SNR dB",
        "estimator",
        "delay (samples)",
        "RMSE raw",
        "RMSE matched",
        "peak dev ± CI95",
    ):
        table.add_column(col, justify="left" if col == "estimator" else "right", no_wrap=True)
    cases: dict[tuple[float, float, float], list[StudyRow]] = {}
    for r in rows:
        cases.setdefault((r.depth_mm, r.rate_cpm, r.snr_db), []).append(r)
    for ci, ((depth, rate, snr), group) in enumerate(cases.items()):
        causal = [r for r in group if r.causal]
        best_raw = min((r.rmse_mm_s2 for r in causal), default=None)
        best_m = min((r.rmse_matched_mm_s2 for r in causal), default=None)
        best_dev = min((abs(r.peak_dev_mm_s2) for r in causal), default=None)
        for j, r in enumerate(group):

            def mark(text: str, best: bool, row: StudyRow = r) -> str:
                return f"[bold]{text}[/bold]" if best and row.causal else text

            table.add_row(
                f"{depth:g}" if j == 0 else "",
                f"{rate:g}" if j == 0 else "",
                f"{snr:g}" if j == 0 else "",
                r.estimator + ("" if r.causal else " †"),
                _fmt(r.delay_samples, 2),
                mark(_fmt(r.rmse_mm_s2), r.rmse_mm_s2 == best_raw),
                mark(_fmt(r.rmse_matched_mm_s2), r.rmse_matched_mm_s2 == best_m),
                mark(
                    f"{_fmt(r.peak_dev_mm_s2)} ± {_fmt(r.peak_dev_ci95_mm_s2)}",
                    abs(r.peak_dev_mm_s2) == best_dev,
                ),
                end_section=j == len(group) - 1 and ci < len(cases) - 1,
            )
    return table


def study_command(
    depth: Annotated[
        list[float] | None, typer.Option("--depth", help="compression depth, mm (repeatable)")
    ] = None,
    rate: Annotated[
        list[float] | None, typer.Option("--rate", help="compression rate, cpm (repeatable)")
    ] = None,
    snr: Annotated[
        list[float] | None, typer.Option("--snr", help="signal-to-noise ratio, dB (repeatable)")
    ] = None,
    estimator: Annotated[
        list[str] | None,
        typer.Option("--estimator", "-e", help="estimator name (repeatable; default: all)"),
    ] = None,
    causal_only: Annotated[
        bool, typer.Option("--causal-only", help="leave out the non-causal (offline) smoothers")
    ] = False,
    param: Annotated[
        list[str] | None,
        typer.Option("--param", "-p", help="estimator parameter NAME.KEY=VALUE (repeatable)"),
    ] = None,
    seed: Annotated[int | None, typer.Option(help="noise seed (default: the study's)")] = None,
    compressions: Annotated[int, typer.Option(min=1, help="compressions per case")] = 30,
    idle: Annotated[float, typer.Option(min=0.0, help="rest before the motion, s")] = 0.5,
    as_json: Annotated[
        bool, typer.Option("--json", help="print the rows as a JSON list on stdout")
    ] = False,
    plot: Annotated[
        Path | None, typer.Option("--plot", help="write PNG figures into this directory")
    ] = None,
) -> None:
    """The simulation study of the acceleration estimators (published grid by default)."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

    from loadcomp.analysis import study
    from loadcomp.processing.estimators import ESTIMATORS, estimator_names

    names = list(estimator) if estimator else estimator_names(causal_only=causal_only)
    if causal_only:
        names = [n for n in names if n in ESTIMATORS and ESTIMATORS[n].causal]
    unknown = [n for n in names if n not in ESTIMATORS]
    if unknown:
        err_console.print(f"[red]unknown estimator(s) {unknown}[/red]; known: {estimator_names()}")
        raise typer.Exit(2)
    params: dict[str, dict[str, Any]] = {}
    for spec in param or []:
        name, key, value = parse_param(spec)
        if name not in ESTIMATORS:
            err_console.print(f"[red]--param {spec}: unknown estimator {name!r}[/red]")
            raise typer.Exit(2)
        params.setdefault(name, {})[key] = value
    traces: list[study.CaseTrace] | None = [] if plot is not None else None
    try:
        with Progress(
            TextColumn("study"),
            BarColumn(),
            MofNCompleteColumn(),
            console=err_console,
            transient=True,
        ) as progress:
            task = progress.add_task("study", total=None)

            def tick(done: int, total: int) -> None:
                progress.update(task, completed=done, total=total)

            rows = study.run_study(
                depths_mm=depth or study.DEFAULT_DEPTHS_MM,
                rates_cpm=rate or study.DEFAULT_RATES_CPM,
                snrs_db=snr or study.DEFAULT_SNRS_DB,
                estimators=names,
                seed=study.DEFAULT_SEED if seed is None else seed,
                n_compressions=compressions,
                idle_s=idle,
                params=params,
                progress=tick,
                traces=traces,
            )
    except ValueError as exc:
        err_console.print(f"[red]error:[/red] {exc}")
        raise typer.Exit(2) from None
    if as_json:
        typer.echo(json.dumps(study.rows_to_json(rows), indent=1))
    else:
        _out_console().print(_study_table(rows))
    if plot is not None and traces is not None:
        paths = study.write_plots(traces, rows, plot, idle_s=idle)
        err_console.print(f"wrote {len(paths)} figures to {plot}")


def _bench_table(res: BenchResult) -> Table:
    from loadcomp.analysis import bench_estimators as be

    fp = res.baselines.get("filterpy_kf_update_us", float("nan"))
    fl = res.baselines.get("fcfe_linalg_update_us", float("nan"))
    table = Table(
        title="Estimator timing (CPython, this machine; medians)",
        caption=(
            f"Baselines measured in the same run: filterpy KalmanFilter predict()+update() "
            f"{fp:.2f} µs/sample; FCFE with numpy.linalg.solve {fl:.2f} µs/sample. "
            "× = baseline time / update time; n/a: non-causal, batch only. "
            f"Targets: update ≤ {be.TARGET_UPDATE_US:g} µs, batch ≥ "
            f"{be.TARGET_BATCH_SAMPLES_PER_S / 1e6:g} M samples/s, kf ≥ "
            f"{be.TARGET_KF_SPEEDUP_VS_FILTERPY:g}× filterpy."
        ),
        header_style="bold",
    )
    for col in (
        "estimator",
        "update µs",
        "ok",
        "published µs",
        "× filterpy",
        "× linalg FCFE",
        "batch Msa/s",
        "ok ",
    ):
        table.add_column(col, justify="left" if col == "estimator" else "right", no_wrap=True)
    for name, fig in res.estimators.items():
        upd = fig.get("update_us")
        bat = fig.get("batch_samples_per_s") or float("nan")
        ok_u = "–" if upd is None else ("✓" if upd <= be.TARGET_UPDATE_US else "✗")
        ok_b = "✓" if bat >= be.TARGET_BATCH_SAMPLES_PER_S else "✗"
        pub = be.PUBLISHED_UPDATE_US.get(name)
        table.add_row(
            name,
            "n/a" if upd is None else f"{upd:.3f}",
            ok_u,
            "" if pub is None else f"{pub:g}",
            "" if upd is None else f"{fp / upd:.1f}",
            "" if upd is None else f"{fl / upd:.1f}",
            f"{bat / 1e6:.1f}",
            ok_b,
        )
    return table


def bench_estimators_command(
    estimator: Annotated[
        list[str] | None,
        typer.Option("--estimator", "-e", help="estimator name (repeatable; default: all)"),
    ] = None,
    n_updates: Annotated[int, typer.Option(min=100, help="updates per timed run")] = 20_000,
    repeats: Annotated[int, typer.Option(min=1, help="timed runs (median)")] = 7,
    batch_samples: Annotated[int, typer.Option(min=1000, help="samples per batch run")] = 1_000_000,
    baseline_samples: Annotated[
        int, typer.Option(min=100, help="samples per timed baseline run")
    ] = 2_000,
    as_json: Annotated[bool, typer.Option("--json", help="print the figures as JSON")] = False,
) -> None:
    """Per-sample update time and batch throughput of every estimator, with baselines."""
    from loadcomp.analysis import bench_estimators as be
    from loadcomp.processing.estimators import ESTIMATORS, estimator_names

    names = list(estimator) if estimator else estimator_names()
    unknown = [n for n in names if n not in ESTIMATORS]
    if unknown:
        err_console.print(f"[red]unknown estimator(s) {unknown}[/red]; known: {estimator_names()}")
        raise typer.Exit(2)
    with err_console.status("timing…") as status:

        def note(what: str) -> None:
            status.update(f"timing {what}…")

        res = be.run_bench(
            names,
            n_updates=n_updates,
            repeats=repeats,
            batch_samples=batch_samples,
            n_baseline=baseline_samples,
            progress=note,
        )
    if as_json:
        typer.echo(json.dumps(res.to_json(), indent=1))
    else:
        _out_console().print(_bench_table(res))


def register(app: typer.Typer, bench: typer.Typer) -> None:
    """Add ``study`` to ``app`` and ``estimators`` to the ``bench`` sub-app."""
    app.command("study")(study_command)
    bench.command("estimators")(bench_estimators_command)
