"""``loadcomp calibrate``: the cell's calibration file from its own measurements.

``loadcomp calibrate --static STATIC.csv --free-air RUN.mcap [--delay-run RUN2.mcap] [--step
STEP.mcap] --out cell1.calibration.yaml``: the load-cell gain (and, unless ``pipeline.yaml`` has
a deflection table, the linear compliance) from the static spring test; the EGM period, the load
cell's low-pass, the tool mass and the arm's mode from the calibration procedure's free-air
recording; the estimators' matching delays from ``--delay-run`` (a single-rate free-air run;
default the free-air recording); the load cell's settling and creep from ``--step`` (the
procedure's spring step; the creep only from a hold ≥ 2 min past the arm's ringing; without it
neither is inverted). Delays are fitted for every registered estimator
(the configured ones with their parameters; those needing the tool accelerometer only when the
recording has it), and the free-air recording ranks them: the file's
``provenance.estimators.deploy`` names the one to deploy per sensor set. Then point
``compensator.calibration`` at the file (:mod:`loadcomp.calibration.procedure`).
:func:`procedure_pipeline` is ``loadcomp run --procedure calibration``'s pipeline (the simulated
cell runs the calibration procedure).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer
from rich.console import Console

if TYPE_CHECKING:
    from loadcomp.processing.estimation import EstimatorConfig
    from loadcomp.processing.settings import NodeSettings

err = Console(stderr=True)


def calibrate_command(
    static: Annotated[Path, typer.Option("--static", help="static spring-rate test CSV")],
    free_air: Annotated[Path, typer.Option("--free-air", help="the calibration procedure's "
                                           "free-air recording (MCAP)")],
    out: Annotated[Path, typer.Option("--out", help="calibration file to write (YAML)")],
    delay_run: Annotated[Path | None, typer.Option("--delay-run", help="single-rate free-air "
                                                   "recording for the delays")] = None,
    step: Annotated[Path | None, typer.Option("--step", help="the spring step's recording "
                                              "(the load cell's settling and creep; MCAP)")] = None,
    config: Annotated[Path | None, typer.Option("--config", "-c", help="pipeline file "
                                                "(default: ./pipeline.yaml)")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print the file's content as JSON")]
    = False,
) -> None:
    """Calibrate the cell from its measurements: static test + free-air identification."""
    from loadcomp.calibration.procedure import calibrate_cell, uncalibrated
    from loadcomp.calibration.settling import CREEP_HOLD_MIN_S
    from loadcomp.processing.compliance import Compliance
    from loadcomp.processing.settings import NodeSettings
    from loadcomp.processing.static_data import load_static_csv
    from loadcomp.processing.static_test import StaticDataError, spring_rate
    from loadcomp.recording.reading import node_inputs
    from loadcomp.runtime.calibration_file import dump_calibration, file_sha256
    from loadcomp.runtime.config import ConfigError, PipelineConfig, load_config

    for f in (static, free_air, delay_run, step):
        if f is not None and not f.exists():
            err.print(f"[red]{f}: no such file[/red]")
            raise typer.Exit(1)
    try:
        path = config or Path("pipeline.yaml")
        cfg = uncalibrated(load_config(path) if path.exists() else
                           PipelineConfig.model_validate({}))
        res = spring_rate(load_static_csv(static))
    except (ConfigError, StaticDataError, ValueError) as e:
        err.print(f"[red]{e}[/red]")
        raise typer.Exit(1) from None
    c = cfg.compensator
    table = (c.compliance_table if c.compliance_table else
             Compliance.linear(res.compliance_mm_per_kgf).table()[1:])
    st = NodeSettings.from_config(cfg)
    sources = {"static_csv": f"{static} sha256:{file_sha256(static)}",
               "compliance": "pipeline.yaml compensator.compliance_table" if c.compliance_table
               else "the static test's linear compliance",
               "free_air": f"{free_air} sha256:{file_sha256(free_air)}"}
    if delay_run is not None:
        sources["delay_run"] = f"{delay_run} sha256:{file_sha256(delay_run)}"
    if step is not None:
        sources["step"] = f"{step} sha256:{file_sha256(step)}"
    try:
        free = node_inputs(free_air)
        cal, _ = calibrate_cell(
            st, res.loadcell_gain, res.u_loadcell_gain, table, free,
            every_estimator(st, accel=free.has_accel),
            delay_run=node_inputs(delay_run) if delay_run else None,
            configured_filter_hz=c.loadcell_filter_hz, cell=cfg.cell, sources=sources,
            step=node_inputs(step) if step else None)
    except ValueError as e:
        err.print(f"[red]{e}[/red]")
        raise typer.Exit(1) from None
    dump_calibration(cal, out)
    if as_json:
        typer.echo(json.dumps(cal.model_dump(mode="json"), indent=1))
        return
    i = cal.provenance["identification"]
    con = Console()
    con.print(f"wrote {out}: EGM period {cal.egm_period_s * 1e3:.4f} ms, load-cell gain "
              f"{cal.loadcell.gain:.5f}, filter {cal.loadcell.filter_stages} section(s) at "
              f"{cal.loadcell.filter_hz} Hz (box: {i['filter']['reported_hz']:g} Hz), tool "
              f"{cal.tool_mass_kg:.3f} kg, arm mode {cal.arm.f_hz:.2f} Hz ζ {cal.arm.zeta:.3f} "
              f"(residual {i['arm']['rms_n']:.2f} N, rigid {i['arm']['rms_rigid_n']:.2f} N)")
    se = i["settling"]
    con.print("settling: not identified (no --step): not inverted" if isinstance(se, str) else
              f"settling: {se['fraction'] * 100:.3f} ± {se['u_fraction'] * 100:.3f} % of a load "
              f"change, τ {se['time_s']:.2f} ± {se['u_time_s']:.2f} s (hold residual "
              f"{se['hold']['rms_n']:.3f} N, without it {se['hold']['rms_none_n']:.3f} N)")
    if not isinstance(se, str):
        con.print("creep: not resolved (the hold is shorter than "
                  f"{CREEP_HOLD_MIN_S:g} s past the arm): not inverted"
                  if se["creep_fraction"] is None else
                  f"creep: {se['creep_fraction'] * 100:.4f} ± {se['u_creep_fraction'] * 100:.4f} "
                  f"% of a load change, τ {se['creep_time_s']:.0f} ± "
                  f"{se['u_creep_time_s']:.0f} s")
    con.print(f"delays (samples): {cal.delays_samples}")
    rank = cal.provenance["estimators"]
    worst = rank["worst_step_kgf"]
    con.print("free-air peaks on the calibration run, worst step |mean| kgf: " + ", ".join(
        f"{k} {v:.3f}" for k, v in worst.items() if v is not None))
    con.print("deploy: " + "; ".join(f"{sensors}: {name} ({worst[name]:.3f} kgf)"
                                    for sensors, name in rank["deploy"].items()))
    con.print(f"set compensator.calibration: {out} in pipeline.yaml")


def every_estimator(st: NodeSettings, *, accel: bool) -> list[EstimatorConfig]:
    """The configured estimators, then every other registered one with its defaults — those
    that need the tool accelerometer only if the recording has it (``accel``): without its
    readings such an estimator has nothing to fit a delay to, nor peaks to be ranked on."""
    from loadcomp.processing.estimation import EstimatorConfig
    from loadcomp.processing.estimators import EGM_FT, estimator_names, sensors

    have = [e.label for e in st.estimators]
    return [*st.estimators, *(EstimatorConfig(n, n) for n in estimator_names()
                              if n not in have and (accel or sensors(n) == EGM_FT))]


def procedure_pipeline(config: Path, procedure: str, directory: Path) -> Path:
    """A copy of the pipeline file ``config`` in ``directory`` whose simulated cell runs the
    named procedure (``calibration``, or a case name such as ``free-80mm-120cpm-20x``): the
    RAPID table and the test object go to ``sim`` (the simulated controller runs them; the
    tests' parameters still go over RWS as for any test). ValueError for an unknown name or a
    real robot (its RAPID program must be given the table: loadcomp does not write RAPID data).
    """
    from loadcomp.runtime.config import load_config
    from loadcomp.sim import CellParams
    from loadcomp.sim.cases import case_params

    cfg = load_config(config)
    if not cfg.services["robot_sim"].enabled:
        raise ValueError("--procedure drives the simulated controller; on a real IRC5 load the "
                         "procedure's table into the RAPID program and run it as any test")
    params = case_params(procedure, CellParams.model_validate(cfg.sim))
    return _derived_pipeline(config, directory / f"pipeline.{procedure}.yaml", {"sim": {
        "test_object": params.test_object,
        "procedure": [s.model_dump() for s in params.procedure]}})


def free_air_pipeline(config: Path, directory: Path) -> Path:
    """A copy of the pipeline file ``config`` in ``directory`` for a free-air reference run
    (``loadcomp run --free-air``): its peaks against 0 N (``peaks.free_air_run``), no reference
    applied to them, and on the simulated cell nothing under the tool (``sim.test_object``)."""
    from loadcomp.runtime.config import load_config

    update: dict[str, dict[str, Any]] = {
        "peaks": {"free_air_run": True, "free_air_reference": None}}
    if load_config(config).services["robot_sim"].enabled:
        update["sim"] = {"test_object": "free"}
    return _derived_pipeline(config, directory / f"{config.stem}.free-air.yaml", update)


def _derived_pipeline(config: Path, out: Path, update: dict[str, dict[str, Any]]) -> Path:
    """``config`` written to ``out`` with its file names absolute and each section of
    ``update`` merged into its own."""
    import yaml

    from loadcomp.runtime.config import resolve_files

    data = resolve_files(yaml.safe_load(config.read_text()) or {}, config.absolute().parent)
    for section, values in update.items():
        data[section] = {**(data.get(section) or {}), **values}
    out.write_text(yaml.safe_dump(data, sort_keys=False))
    return out


def register(app: typer.Typer, bench: typer.Typer) -> None:
    """Add ``calibrate`` to ``app``."""
    app.command("calibrate")(calibrate_command)
