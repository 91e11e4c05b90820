"""``loadcomp diagnose``: a campaign case's peak deviations split into their causes, against the
simulated cell's truth (:mod:`loadcomp.analysis.diagnose`)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.console import Console
from rich.table import Table

from loadcomp.commands.analysis import ConfigOpt, _config

if TYPE_CHECKING:
    from loadcomp.analysis.diagnose import CaseDiagnosis

err = Console(stderr=True)


def campaign_seed(case: str) -> int:
    """The seed the campaign gives ``case`` (the 15 lab cases from 1, the generalisation set
    from its own first seed, +1 per case; any other case 1)."""
    from loadcomp.sim import GENERALISATION_SEED, generalisation_cases, validation_cases

    for first, cases in ((1, validation_cases()), (GENERALISATION_SEED, generalisation_cases())):
        if case in cases:
            return first + cases.index(case)
    return 1


def diagnose_command(
    case: Annotated[str, typer.Argument(
        help="a case name (e.g. TA22-50mm-100cpm), or a recording of the simulated cell")],
    estimator: Annotated[list[str] | None, typer.Option(
        "--estimator", "-e", help="estimators to diagnose [default: diff, harmonic, arm, "
        "accel_kfl]")] = None,
    seed: Annotated[int | None, typer.Option(
        help="the session's seed [default: the campaign's for this case]")] = None,
    config: ConfigOpt = None,
    as_json: Annotated[bool, typer.Option("--json", help="machine-readable output")] = False,
) -> None:
    """Why a case's peaks deviate (simulated cell, its truth): each estimator's mean deviation
    split into the acceleration error, the load cell's force-front error and the peak shape.
    A recording (a live run of the simulated cell, or ``simulate``'s) is replayed through its own
    settings (``-e``: other estimators) and diagnosed against the truth it recorded."""
    from loadcomp.analysis.diagnose import DIAGNOSED, diagnose_case, diagnose_recording

    if case.endswith(".mcap") or Path(case).is_file():
        from loadcomp.commands.analysis import _recorded_rate, parse_estimators
        from loadcomp.recording.reading import settings_from_metadata
        from loadcomp.recording.stored import read_metadata

        path = Path(case)
        if not path.is_file():
            err.print(f"[red]{path}: no such file[/red]")
            raise typer.Exit(1)
        meta = read_metadata(path)
        st = settings_from_metadata(meta)
        rate, source = (_recorded_rate(path, list(st.estimators)) if estimator
                        else (None, ""))
        ests = parse_estimators(estimator, rate_cpm=rate, rate_source=source,
                                known={e.label: e for e in st.estimators})
        try:
            with err.status(f"replaying {path}"):
                _show(diagnose_recording(path, ests, meta), as_json)
        except ValueError as e:
            err.print(f"[red]{e}[/red]")
            raise typer.Exit(2) from None
        return
    cfg = _config(config)
    if cfg.compensator.calibration is None:
        err.print("[red]the pipeline names no calibration file[/red] (compensator.calibration): "
                  "the diagnosis runs the estimators as calibrated")
        raise typer.Exit(2)
    seed = campaign_seed(case) if seed is None else seed
    try:
        with err.status(f"simulating {case} (seed {seed})"):
            d = diagnose_case(cfg, case, seed, tuple(estimator) if estimator else DIAGNOSED)
    except (KeyError, ValueError) as e:
        err.print(f"[red]{e}[/red]")
        raise typer.Exit(2) from None
    _show(d, as_json)


def _show(d: CaseDiagnosis, as_json: bool) -> None:
    if as_json:
        typer.echo(json.dumps(d.describe(), indent=1))
        return
    what = d.case if d.seed is None else f"{d.case}, seed {d.seed}"
    t = Table(title=f"{what}: mean over the counted peaks, kgf")
    for col in ("estimator", "n", "dev", "accel", "front", "shape", "a rms mm/s²"):
        t.add_column(col, justify="left" if col == "estimator" else "right")
    for r in d.rows:
        t.add_row(r.estimator, str(r.n), f"{r.deviation_kgf:+.3f}", f"{r.acceleration_kgf:+.3f}",
                  f"{r.force_front_kgf:+.3f}", f"{r.peak_shape_kgf:+.3f}",
                  f"{r.accel_rms_mm_s2:.0f}")
    c = Console()
    c.print(t)
    c.print(f"dev = accel + front + shape. accel: m·(a_est − a_tool); front (the load cell's "
            f"force front): F_mes − (F_contact − m·a_tool); shape: the rest (the reference "
            f"peaks elsewhere, or sharper). Truth offset "
            f"{d.truth_offset_ms:+.2f} ms onto the force timeline; front rms "
            f"{d.front_rms_n:.2f} N; tool {d.tool_mass_kg:.3f} kg.")


def register(app: typer.Typer, bench: typer.Typer) -> None:
    """Add ``diagnose`` to ``app``."""
    app.command("diagnose")(diagnose_command)
