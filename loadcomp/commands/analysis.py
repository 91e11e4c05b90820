"""Offline analysis commands: ``simulate``, ``replay``, ``campaign``, ``identify-delay`` and
``bench replay`` (``report``: :mod:`loadcomp.commands.report`).

All of them run the node's code (:mod:`loadcomp.processing.node`) without sockets or wall clock;
figures go
to stdout (``--json`` for machine-readable), progress bars and messages to stderr.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TaskProgressColumn, TextColumn, TimeElapsedColumn

from loadcomp.commands.pipeline import load_pipeline
from loadcomp.processing.estimation import EstimatorConfig
from loadcomp.runtime.config import ConfigError, PipelineConfig

err = Console(stderr=True)

EstimatorOpt = Annotated[
    list[str] | None,
    typer.Option("--estimator", "-e",
                 help="estimator NAME or NAME:key=value,... (repeat for several)"),
]
ConfigOpt = Annotated[
    Path | None, typer.Option("--config", "-c", help="pipeline file (default: ./pipeline.yaml, "
                              "else the default pipeline shipped with loadcomp)")]


def _config(path: Path | None) -> PipelineConfig:
    """``--config``, else ./pipeline.yaml, else the shipped default pipeline (the simulated cell
    with its calibration file, as ``run --sim`` has it; not a bare, uncalibrated config)."""
    p = path if path is not None else Path("pipeline.yaml")
    try:
        if path is None and not p.exists():
            from loadcomp.commands.pipeline import parse_pipeline
            from loadcomp.runtime.config import default_pipeline_data

            err.print("no ./pipeline.yaml: the default pipeline shipped with loadcomp")
            return parse_pipeline(default_pipeline_data(), "the default pipeline")
        return load_pipeline(p)
    except ConfigError as e:
        err.print(f"[red]invalid pipeline file[/red]\n{e}")
        raise typer.Exit(2) from None


def _value(text: str) -> float | int | str | bool:
    low = text.lower()
    if low in ("true", "false"):
        return low == "true"
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return text


def parse_estimators(specs: list[str] | None, *, rate_cpm: float | None = None,
                     rate_source: str = "",
                     known: dict[str, EstimatorConfig] | None = None
                     ) -> list[EstimatorConfig] | None:
    """``NAME`` or ``NAME:key=value,...``; a name the recording already has keeps its params
    and delay. An estimator that needs the compression rate (a ``rate_cpm`` parameter: the
    harmonic ones) and has none gets ``rate_cpm``, taken from ``rate_source`` (said on stderr);
    with no rate at all it is refused (exit 2), ``rate_source`` then saying why there is none."""
    from loadcomp.processing.estimators import ESTIMATORS, estimator_params

    if not specs:
        return None
    out = []
    for spec in specs:
        name, _, rest = spec.partition(":")
        name = name.strip()
        if name not in ESTIMATORS:
            err.print(f"[red]unknown estimator {name!r}[/red]; known: {', '.join(ESTIMATORS)}")
            raise typer.Exit(2)
        params: dict[str, Any] = {}
        for kv in filter(None, rest.split(",")):
            k, _, v = kv.partition("=")
            params[k.strip()] = _value(v.strip())
        base = known.get(name) if known and not params else None
        if base is not None:
            params = dict(base.params)
        if "rate_cpm" in estimator_params(name) and "rate_cpm" not in params:
            if rate_cpm is None:
                err.print(f"[red]estimator {name!r} needs the compression rate[/red]: give "
                          f"-e {name}:rate_cpm=R (compressions/min); "
                          f"{rate_source or 'nothing here gives one'}")
                raise typer.Exit(2)
            params["rate_cpm"] = rate_cpm
            err.print(f"{name}: rate_cpm {rate_cpm:g} from {rate_source}")
        out.append(EstimatorConfig(name, name, tuple(sorted(params.items())),
                                   base.delay_samples if base is not None else None))
    labels = [e.label for e in out]
    if len(set(labels)) != len(labels):
        err.print(f"[red]duplicate estimators {labels}[/red]")
        raise typer.Exit(2)
    return out


def _recorded_rate(file: Path, estimators: list[EstimatorConfig]) -> tuple[float | None, str]:
    """The compression rate (cpm) a recording gives, and where it comes from: an estimator it
    ran with a ``rate_cpm``, else its test state when every running state has the same rate;
    otherwise (None, why not)."""
    from loadcomp.proto import loadcomp_pb2 as pb
    from loadcomp.recording.stored import iter_recorded, topics_of
    from loadcomp.runtime.topics import TEST_STATE

    for e in estimators:
        if "rate_cpm" in dict(e.params):
            return float(dict(e.params)["rate_cpm"]), f"the recording's {e.label} estimator"
    topics = [t for t in topics_of(file) if t.endswith("/" + TEST_STATE)]
    states = [pb.TestState.FromString(r.data) for r in iter_recorded(file, topics)]
    rates = sorted({s.rate_cpm for s in states if s.running and s.rate_cpm > 0})
    if len(rates) == 1:
        return rates[0], "the recording's test state"
    if rates:
        return None, f"the recording ran at several rates ({', '.join(f'{r:g}' for r in rates)} " \
            "cpm)"
    return None, "the recording has no estimator with a rate_cpm nor a running test state"


def _progress() -> Progress:
    return Progress(TextColumn("{task.description}"), BarColumn(), TaskProgressColumn(),
                    TimeElapsedColumn(), console=err, transient=True)


def _stage_progress(prog: Progress) -> Any:
    tasks: dict[str, Any] = {}

    def cb(stage: str, frac: float) -> None:
        key = stage.split(" ")[0]
        if key not in tasks:
            tasks[key] = prog.add_task(stage, total=1.0)
        prog.update(tasks[key], completed=min(max(frac, 0.0), 1.0), description=stage)

    return cb


def _print_peak_table(peaks: dict[str, Any], source: str, as_json: bool, tol: float,
                      u_rel: float = 0.0) -> None:
    from loadcomp.analysis.report import build_report, print_report, report_json

    rep = build_report(peaks, source=source, tolerance_kgf=tol, reference_u_rel=u_rel)
    if as_json:
        typer.echo(report_json(rep))
    else:
        print_report(rep)


# --------------------------------------------------------------------------- simulate
def simulate_command(
    case: Annotated[str, typer.Option(help="case, e.g. TA22-50mm-120cpm or free-80mm-100cpm-10x")],
    out: Annotated[Path, typer.Option("--out", "-o", help="MCAP file to write")],
    seed: Annotated[int, typer.Option(help="seed of the simulated cell")] = 1,
    estimator: EstimatorOpt = None,
    config: ConfigOpt = None,
    rdt_rate: Annotated[float | None, typer.Option(
        "--rdt-rate", help="the Net F/T's RDT rate, Hz (default: the pipeline's sim section)")]
    = None,
    calibrate: Annotated[bool, typer.Option(
        help="gain and compliance from the simulated cell's static tests (as the campaign) "
             "instead of the pipeline's compensator settings")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="the peak table as JSON")] = False,
) -> None:
    """Simulate a case offline: the recording a live run would make, much faster."""
    from loadcomp.analysis.simulate import case_session, simulate
    from loadcomp.processing.settings import NodeSettings

    cfg = _config(config)
    try:
        params = case_session(case, seed, cfg)
        if rdt_rate is not None:
            params = params.model_copy(update={"rdt_rate_hz": rdt_rate})
    except ValueError as e:
        err.print(f"[red]{e}[/red]")
        raise typer.Exit(2) from None
    rate = params.procedure[0].rate_cpm
    ests = parse_estimators(estimator, rate_cpm=rate, rate_source=f"the case {case}")
    st = NodeSettings.from_config(cfg, estimators=ests)  # -e too: the file's delays, arm mode
    if calibrate:
        from dataclasses import replace

        from loadcomp.analysis.lab import static_calibration
        from loadcomp.sim import cell_params

        cal = static_calibration(cell_params(cfg))
        st = replace(st, calibration=replace(st.calibration, gain=cal.gain),
                     compliance=cal.compliance())
        err.print(f"static calibration: gain {cal.gain:.5f}, deflection table of "
                  f"{len(cal.table)} loads")
    elif st.calibration.gain == 1.0:
        err.print("note: the load-cell gain is uncalibrated (compensator.gain 1.0); see "
                  "`loadcomp spring-rate` or --calibrate")
    out.parent.mkdir(parents=True, exist_ok=True)
    with err.status(f"simulating {case} (seed {seed})"):
        res = simulate(params, cfg, st, output=out, case=case)
    err.print(f"{out}: {res.duration_s:.1f} s session, "
              + ", ".join(f"{t.split('/', 1)[-1]} {n}" for t, n in res.messages.items()))
    _print_peak_table(res.result.peaks, str(out), as_json, cfg.peaks.tolerance_kgf,
                      cfg.peaks.reference_u_rel)


# --------------------------------------------------------------------------- replay
def replay_command(
    file: Annotated[Path, typer.Argument(help="MCAP recording")],
    out: Annotated[Path, typer.Option("--out", "-o", help="MCAP file to write")],
    estimator: EstimatorOpt = None,
    as_json: Annotated[bool, typer.Option("--json", help="the peak table as JSON")] = False,
) -> None:
    """Replay a recording offline through the node; writes raw + new estimate/force/peak."""
    from loadcomp.recording.reading import settings_from_metadata
    from loadcomp.recording.replay import replay
    from loadcomp.recording.stored import read_metadata

    if not file.exists():
        err.print(f"[red]{file}: no such file[/red]")
        raise typer.Exit(1)
    st = settings_from_metadata(read_metadata(file))
    known = {e.label: e for e in st.estimators}
    rate, source = _recorded_rate(file, list(st.estimators)) if estimator else (None, "")
    ests = parse_estimators(estimator, rate_cpm=rate, rate_source=source, known=known)
    with err.status(f"replaying {file}"):
        res = replay(file, out, estimators=ests)
    msg = f"{out}: estimators {', '.join(res.estimators)}"
    if res.late_forces:
        msg += f", {res.late_forces} late force samples"
    err.print(msg)
    from loadcomp.analysis.report import report_file

    rep = report_file(out)
    _print_peak_table(res.peaks, str(out), as_json, rep.tolerance_kgf, rep.reference_u_rel)


# --------------------------------------------------------------------------- campaign
def campaign_command(
    as_json: Annotated[bool, typer.Option("--json", help="rows as a JSON list")] = False,
    plot: Annotated[Path | None, typer.Option(help="write PNG figures into this directory")]
    = None,
    case: Annotated[list[str] | None, typer.Option("--case", help="only these cases")] = None,
    estimator: Annotated[list[str] | None,
                         typer.Option("--estimator", "-e", help="estimators to compare")] = None,
    jobs: Annotated[int, typer.Option(help="worker processes")] = 2,
    seed: Annotated[int | None, typer.Option(
        help="seed of the first case (+1 per case) [default: 1; with --generalise 101]")] = None,
    generalise: Annotated[bool, typer.Option(
        "--generalise", help="the cases outside the lab's 15 (30–80 mm, 60–140 cpm, the custom "
        "spring, free air), other seeds: does the one calibration hold beyond them")] = False,
    config: ConfigOpt = None,
    method: Annotated[str, typer.Option(
        help="loadcomp (ours: every estimator, ablations) | thesis (the study's method: "
             "published estimators, tare at contact, no filter inversion, lab reference)")]
    = "loadcomp",
    perturb: Annotated[bool, typer.Option(
        "--perturb", help="move each dynamic parameter of the cell ±20 % (and the filter "
        "structure), re-calibrate, rerun the cases: how far the deviations move")] = False,
    perturb_only: Annotated[list[str] | None, typer.Option(
        "--perturb-only", help="with --perturb: only these perturbations, e.g. "
        "'backlash_mm×1.2' or 'ft_filter_stages=3'")] = None,
    free_air_reference: Annotated[bool, typer.Option(
        "--free-air-reference", help="also each case less a free-air run of its motion (the "
        "same depth and rate, its own seed): the systematic error the load cell shows in free "
        "air, subtracted")] = False,
) -> None:
    """The lab's validation cases on the simulated cell, every estimator, and the ablations."""
    if perturb:
        _perturb(_config(config), case, estimator, perturb_only, jobs, as_json,
                 free_air_reference)
        return
    from loadcomp.analysis.campaign import (
        DEFAULT_ESTIMATORS,
        plot_campaign,
        print_campaign,
        run_campaign,
    )

    cfg = _config(config)
    if generalise:
        from loadcomp.sim import GENERALISATION_SEED, generalisation_cases

        case = case or generalisation_cases()
        seed = GENERALISATION_SEED if seed is None else seed
    seed = 1 if seed is None else seed
    if method == "thesis":
        from loadcomp.commands.thesis import thesis_campaign

        thesis_campaign(cfg, case, seed, jobs, as_json)
        return
    if method != "loadcomp":
        err.print(f"[red]unknown method {method!r}[/red]: loadcomp or thesis")
        raise typer.Exit(2)
    names = tuple(estimator) if estimator else DEFAULT_ESTIMATORS
    with _progress() as prog:
        task = prog.add_task("campaign", total=1)

        def cb(stage: str, done: int, total: int) -> None:
            prog.update(task, description=stage, completed=done, total=max(total, 1))

        try:
            res = run_campaign(cfg, cases=case, estimators=names, seed=seed, jobs=jobs,
                               progress=cb, free_air_reference=free_air_reference)
        except ValueError as e:
            err.print(f"[red]{e}[/red]")
            raise typer.Exit(2) from None
    tol = cfg.peaks.tolerance_kgf
    if as_json:
        typer.echo(json.dumps(res.rows + res.reference_rows, indent=1))
    else:
        print_campaign(res, tol, Console(width=max(Console().width, 200)))
    if plot is not None:
        for p in plot_campaign(res, str(plot), tol):
            err.print(f"wrote {p}")


def _perturb(cfg: Any, cases: list[str] | None, estimators: list[str] | None,
             only: list[str] | None, jobs: int, as_json: bool, free_air_reference: bool
             ) -> None:
    from loadcomp.analysis.perturb import PERTURB_CASES, run_perturb

    with _progress() as prog:
        task = prog.add_task("perturbations", total=1)

        def cb(stage: str, done: int, total: int) -> None:
            prog.update(task, description=stage, completed=done, total=max(total, 1))

        rows = run_perturb(cfg, cases=cases or PERTURB_CASES,
                           estimators=estimators or ("diff", "harmonic", "arm"), only=only,
                           jobs=jobs, progress=cb, free_air_reference=free_air_reference)
    if as_json:
        typer.echo(json.dumps(rows, indent=1))
        return
    from rich.table import Table

    names = sorted({k for r in rows for k in r["worst_kgf"]})
    kinds = [("worst_kgf", "shift_kgf", "")]
    if free_air_reference:
        kinds.append(("worst_ref_kgf", "shift_ref_kgf", " less ref"))
    t = Table(title="Perturbed cell, re-calibrated: worst |mean peak deviation| over the cases, "
                    "kgf (shift from nominal)" + ("; less ref: less a free-air run of each "
                                                  "case's motion on the same cell"
                                                  if free_air_reference else ""))
    t.add_column("perturbation")
    for n in names:
        for _w, _s, suffix in kinds:
            t.add_column(n + suffix, justify="right")
    t.add_column("identified", justify="right")
    for r in rows:
        i = r["identified"]
        t.add_row(r["perturbation"], *[f"{r[w][n]:.3f} ({r[s][n]:+.3f})" if n in r[w] else "—"
                                       for n in names for w, s, _suffix in kinds],
                  f"{i['filter_stages']}×{i['filter_hz']:g} Hz, arm {i['arm_f_hz']:.2f} Hz "
                  f"ζ {i['arm_zeta']:.3f}")
    Console(width=max(Console().width, 160)).print(t)


# --------------------------------------------------------------------------- identify-delay
def identify_delay_command(
    file: Annotated[Path, typer.Argument(help="a free-air recording (compressions in air)")],
    estimator: EstimatorOpt = None,
    as_json: Annotated[bool, typer.Option("--json", help="machine-readable output")] = False,
) -> None:
    """Identify each estimator's matching delay from free-air compressions (F_mes = −m·a)."""
    from dataclasses import replace

    import numpy as np

    from loadcomp.calibration.delay import fit_delays
    from loadcomp.processing.offline import run_node
    from loadcomp.recording.reading import node_inputs, settings_from_metadata
    from loadcomp.recording.stored import read_metadata

    if not file.exists():
        err.print(f"[red]{file}: no such file[/red]")
        raise typer.Exit(1)
    st = settings_from_metadata(read_metadata(file))
    rate, source = _recorded_rate(file, list(st.estimators)) if estimator else (None, "")
    ests = parse_estimators(estimator, rate_cpm=rate, rate_source=source,
                            known={e.label: e for e in st.estimators})
    if ests is not None:
        st = st.with_estimators(ests)
    inp = node_inputs(file)
    ref = inp.reference
    if ref is not None and len(ref) and float(np.max(ref.force_n)) > 2:
        err.print("[red]this recording has contact forces: identify-delay needs free air[/red]")
        raise typer.Exit(1)
    res = run_node(inp, replace(st, delay_matching=False))
    try:
        fits = fit_delays(res, inp.pose.z_mm)
    except ValueError as e:
        err.print(f"[red]{e}[/red]")
        raise typer.Exit(1) from None
    bank = st.bank(live=False)
    rows: list[dict[str, Any]] = [
            {"estimator": f.estimator, "delay_samples": f.delay_samples, "delay_s": f.delay_s,
             "nominal_samples": bank.estimators[f.estimator].delay_samples,
             "rms_n": f.rms_n, "samples": f.samples} for f in fits]
    if as_json:
        typer.echo(json.dumps(rows, indent=1))
        return
    from rich.table import Table

    t = Table(title=f"Identified matching delays — {file}",
              caption="delay: the estimate at pose time τ describes τ − delay (both streams on "
                      "the host timeline); put it in pipeline.yaml as delay_samples")
    for c in ("estimator", "delay (samples)", "delay (ms)", "nominal (samples)", "residual N"):
        t.add_column(c, justify="right")
    for r in rows:
        t.add_row(r["estimator"], f"{r['delay_samples']:.2f}", f"{r['delay_s'] * 1e3:.2f}",
                  f"{r['nominal_samples']:.2f}", f"{r['rms_n']:.3f}")
    Console().print(t)
    typer.echo("estimator:\n  estimators:")
    for r in rows:
        typer.echo(f"    - {{name: {r['estimator']}, delay_samples: {r['delay_samples']:.2f}}}")


# --------------------------------------------------------------------------- bench
def bench_replay_command(
    as_json: Annotated[bool, typer.Option("--json", help="machine-readable output")] = False,
    duration_s: Annotated[float, typer.Option(help="length of the synthesised recording, s")]
    = 3600.0,
    estimator: Annotated[list[str] | None,
                         typer.Option("--estimator", "-e", help="estimators (default: the "
                                      "four published)")] = None,
    input_file: Annotated[Path | None, typer.Option("--input", help="replay this recording "
                                                    "instead of synthesising one")] = None,
    config: ConfigOpt = None,
) -> None:
    """Replay throughput: real-time factor of a replay over a long recording (synthesised with
    the pipeline's settings: its calibration, its wait bound)."""
    from loadcomp.analysis.bench_replay import run_bench
    from loadcomp.processing.estimators import PUBLISHED

    names = tuple(estimator) if estimator else PUBLISHED
    cfg = _config(config)
    with _progress() as prog:
        res = run_bench(cfg, duration_s=duration_s, estimators=names, input_path=input_file,
                        progress=_stage_progress(prog))
    if as_json:
        typer.echo(json.dumps(res, indent=1))
        return
    c = Console()
    c.print(f"replayed {res['duration_s']:.0f} s ({res['samples']['poses']} poses, "
            f"{res['samples']['wrenches']} wrenches) with {', '.join(res['estimators'])} "
            f"in {res['wall_s']:.1f} s: [bold]{res['realtime_factor']:.0f}× real time[/bold] "
            f"(target ≥ 30×; reading in a second process), "
            f"{res['realtime_factor_one_process']:.0f}× in one process"
            f"{'' if res['same_output'] else ' [red](outputs differ)[/red]'}; "
            f"output {res['bytes']['output'] / 1e6:.0f} MB")


def register(app: typer.Typer, bench: typer.Typer) -> None:
    """Add the analysis commands to ``app`` and ``bench replay`` to ``bench``."""
    app.command("simulate")(simulate_command)
    app.command("replay")(replay_command)
    app.command("campaign")(campaign_command)
    app.command("identify-delay")(identify_delay_command)
    bench.command("replay")(bench_replay_command)


_ = sys
