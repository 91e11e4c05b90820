"""Operations commands: ``bench pipeline``, ``bench bus``."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.table import Table


def _fmt(v: float) -> str:
    return "n/a" if isinstance(v, float) and math.isnan(v) else f"{v:.3f}"


def print_pipeline_report(r: dict[str, Any], console: Console) -> None:
    tg = r["targets"]
    t = Table(title=f"pipeline bench: {r['duration_s']:g} s at RDT {r['rdt_rate_hz']:g} Hz "
                    f"({r['rdt_records_per_datagram']} record(s) per datagram), estimators "
                    f"{', '.join(r['estimators'])}")
    for col in ("figure", "value", "target", "ok"):
        t.add_column(col)

    def row(name: str, value: float, target: float | None, unit: str = "") -> None:
        ok = "" if target is None else ("yes" if value <= target else "NO")
        t.add_row(
            name, f"{_fmt(value)} {unit}", "" if target is None else f"≤ {target:g} {unit}", ok
        )

    row("processing p50", r["proc_p50_ms"], tg.get("proc_p50_ms"), "ms")
    row("processing p99", r["proc_p99_ms"], tg.get("proc_p99_ms"), "ms")
    row("processing max", r["proc_max_ms"], None, "ms")
    row("CPU of the pipeline's services", r["pipeline_cpu_pct"], tg["pipeline_cpu_pct"],
        "% of a core")
    for hop, st in r["hops"].items():
        row(f"hop {hop} p50 / p99", st["p50_ms"], None, f"/ {_fmt(st['p99_ms'])} ms")
    for name, d in r["alignment_delay_ms"].items():
        row(f"alignment delay {name} (inherent)", d, None, "ms")
    row("compensator work per sample (no bus)", r["compensator_us_per_sample"], None, "µs")
    t.add_row(
        "wrench offered / received / published / recorded",
        f"{r['offered']} / {r['received']} / {r['published']} / {r['recorded']}",
        "",
        "",
    )
    row("wrenches per bus sample", r["wrenches_per_batch"], None)
    for stream, n in r["lost_by_stream"].items():
        t.add_row(f"lost: {stream}", str(n), "0", "yes" if n == 0 else "NO")
    t.add_row(
        "forces recorded", ", ".join(f"{k}: {v}" for k, v in r["forces_recorded"].items()), "", ""
    )
    t.add_row("forces late (hit the bound)", str(r["forces_late"]), "0", "")
    console.print(t)
    s = Table(title="services", show_lines=False)
    for col in ("service", "CPU %", "RSS start MB", "RSS end MB", "growth MB",
                f"≤ {tg['rss_growth_mb']:g} MB", "2nd half MB"):
        s.add_column(col)
    for name, v in r["services"].items():
        s.add_row(
            name,
            f"{v['cpu_pct']:.1f}",
            f"{v['rss_start_mb']:.1f}",
            f"{v['rss_end_mb']:.1f}",
            f"{v['rss_growth_mb']:+.2f}",
            "yes" if v["rss_growth_mb"] <= tg["rss_growth_mb"] else "NO",
            f"{v.get('rss_growth_2nd_half_mb', float('nan')):+.2f}",
        )
    if "probe_cpu_pct" in r:
        s.add_row("(the benchmark's probe)", f"{r['probe_cpu_pct']:.1f}", "", "", "", "", "")
    console.print(s)
    if "probe_us_per_sample" in r:
        console.print(f"baseline, same run: the probe receives {r['bus_samples_per_s']:.0f} Zenoh "
                      f"samples/s at {_fmt(r['probe_us_per_sample'])} µs of CPU each (a "
                      "subscriber that does nothing with them)")


def print_bus_report(r: dict[str, Any], console: Console) -> None:
    t = Table(title=f"bus bench: one Zenoh stream, {r['payload_bytes']} B samples, "
                    f"{r['duration_s']:g} s per rate")
    for col in ("rate Hz", "received/s", "subscriber % of a core", "µs per sample",
                "publisher % of a core", "µs per sample"):
        t.add_column(col)
    for x in r["rates"]:
        t.add_row(f"{x['rate_hz']:g}", f"{x['received_per_s']:.0f}", f"{x['sub_cpu_pct']:.2f}",
                  f"{x['sub_us_per_sample']:.0f}", f"{x['pub_cpu_pct']:.2f}",
                  f"{x['pub_us_per_sample']:.0f}")
    console.print(t)


def register(app: typer.Typer, bench: typer.Typer) -> None:
    @bench.command("bus")
    def bench_bus(
        rates: Annotated[str, typer.Option(help="rates to measure, Hz, comma-separated")
                         ] = "100,250,1000",
        duration: Annotated[float, typer.Option(help="seconds measured per rate")] = 5.0,
        payload: Annotated[int, typer.Option(help="bytes per sample")] = 200,
        as_json: Annotated[bool, typer.Option("--json", help="all figures as JSON")] = False,
    ) -> None:
        """CPU one Zenoh stream costs its publisher and its subscriber, per rate (two processes
        on 127.0.0.1): the bus's share of ``bench pipeline``'s figure."""
        from loadcomp.analysis.bench_bus import run_bus_bench

        try:
            hz = [float(x) for x in rates.split(",") if x.strip()]
        except ValueError:
            raise typer.BadParameter(f"not a list of rates: {rates!r}", param_hint="--rates"
                                     ) from None
        if not hz or min(hz) <= 0:
            raise typer.BadParameter("rates must be positive", param_hint="--rates")
        result = run_bus_bench(hz, duration, payload)
        if as_json:
            typer.echo(json.dumps(result, indent=2, default=float))
        else:
            print_bus_report(result, Console())

    @bench.command("pipeline")
    def bench_pipeline(
        duration: Annotated[float, typer.Option(help="seconds of streaming to measure")] = 60.0,
        rdt_rate: Annotated[
            float, typer.Option("--rdt-rate", help="Net F/T RDT rate, Hz")
        ] = 1000.0,
        as_json: Annotated[bool, typer.Option("--json", help="all figures as JSON")] = False,
        workdir: Annotated[Path | None, typer.Option(help="keep the run's files here")] = None,
        config: Annotated[
            Path | None, typer.Option("--config", "-c", help="base pipeline (ports are replaced)")
        ] = None,
        estimators: Annotated[
            str, typer.Option(help="estimators deployed, comma-separated (default: diff, ldd, "
                              "kf and the best causal of ours)")
        ] = "",
    ) -> None:
        """Latency, throughput, loss, CPU and memory of the live pipeline (all processes real)."""
        from loadcomp.analysis.bench_pipeline import DEPLOYED, run_bench

        names = [n.strip() for n in estimators.split(",") if n.strip()] or list(DEPLOYED)
        result = run_bench(duration, rdt_rate, workdir, config, names)
        if as_json:
            typer.echo(json.dumps(result, indent=2, default=float))
        else:
            print_pipeline_report(result, Console())
