"""Recording commands: ``loadcomp recover`` (rescue a killed recorder's file), ``loadcomp play``
(publish a recording back onto Zenoh at its recorded pace) and ``loadcomp bench recording``."""

from __future__ import annotations

import json
import tempfile
import threading
import time
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

err_console = Console(stderr=True)


def register(app: typer.Typer, bench: typer.Typer) -> None:
    """Add ``recover``, ``import-ref`` and ``play`` to the ``loadcomp`` command line."""

    @app.command()
    def recover(
        file: Annotated[Path, typer.Argument(help="MCAP file, e.g. left by a killed recorder")],
        out: Annotated[
            Path | None, typer.Option("--out", "-o", help="output (default: <stem>.recovered.mcap)")
        ] = None,
        force: Annotated[bool, typer.Option(help="overwrite the output if it exists")] = False,
        as_json: Annotated[bool, typer.Option("--json", help="machine-readable report")] = False,
    ) -> None:
        """Rewrite every complete chunk/record of FILE into a valid MCAP file; report what was lost.

        Exit code 0 when the file was rewritten (even if a cut tail was lost; the report says what),
        1 when nothing could be written (not MCAP, empty, unreadable)."""
        from loadcomp.recording.recover import RecoverError
        from loadcomp.recording.recover import recover as do_recover

        try:
            report = do_recover(file, out, force=force)
        except RecoverError as err:
            err_console.print(f"[red]{err}[/red]")
            raise typer.Exit(1) from None
        if as_json:
            typer.echo(json.dumps(report.to_dict(), indent=2))
            return
        for line in report.lines():
            typer.echo(line)

    @app.command("import-ref")
    def import_ref(
        file: Annotated[Path, typer.Argument(help="the IDS3010 standalone software's export "
                                             "(text: Date:, Channels:, SampleInterval:, "
                                             "SampleCount:, then the samples)")],
        into: Annotated[Path, typer.Option("--into", help="the run's MCAP recording (read only)")],
        out: Annotated[Path | None, typer.Option(
            "--out", "-o", help="the copy to write (default: <run>.ref.mcap)")] = None,
        replace: Annotated[bool, typer.Option(
            help="drop the run's own ref/depth (e.g. the simulated interferometer)")] = False,
        as_json: Annotated[bool, typer.Option("--json", help="machine-readable report")] = False,
    ) -> None:
        """Align the interferometer's export to the run's EGM stream (cross-correlation) and write
        a copy of the run with it as ref/depth; report the alignment and its residual."""
        from dataclasses import asdict

        from loadcomp.recording.import_ref import ImportRefError
        from loadcomp.recording.import_ref import import_ref as do_import

        try:
            dst, al = do_import(file, into, out, replace=replace)
        except ImportRefError as err:
            err_console.print(f"[red]{err}[/red]")
            raise typer.Exit(1) from None
        if as_json:
            typer.echo(json.dumps({"output": str(dst), **asdict(al)}, indent=2, default=float))
            return
        typer.echo(f"wrote {dst}: {al.samples} interferometer samples inside the run, start at "
                   f"{al.start_ns} ns, correlation {al.correlation:+.4f}, scale {al.scale:+.5f}, "
                   f"alignment residual {al.residual_mm * 1000:.1f} µm RMS, drift between the "
                   f"halves {al.drift_ns / 1e6:+.1f} ms")

    @app.command()
    def play(
        file: Annotated[Path, typer.Argument(help="MCAP recording")],
        rate: Annotated[float, typer.Option(help="speed factor (2 = twice as fast)")] = 1.0,
        topics: Annotated[
            list[str] | None,
            typer.Option("--topics", "-t", help="key expressions to play (repeat or comma-separate)"
                         "; with or without the cell prefix, e.g. robot/pose, 'force/*'"),
        ] = None,
        config: Annotated[
            Path, typer.Option("--config", "-c", help="pipeline file (Zenoh)")
        ] = Path("pipeline.yaml"),
        wait: Annotated[float, typer.Option(help="longest wait for a subscriber, s")] = 2.0,
    ) -> None:
        """Publish FILE onto Zenoh at its recorded pace, like ros2 bag play.

        Live services can run against it; log_time deltas / rate set the pace. Ctrl-C stops."""
        from loadcomp.recording.play import PlayError
        from loadcomp.recording.play import play as do_play
        from loadcomp.runtime.config import ConfigError, load_config
        from loadcomp.runtime.signals import StopOnSignal

        try:
            cfg = load_config(config)
        except ConfigError as err:
            err_console.print(f"[red]invalid pipeline file[/red]\n{err}")
            raise typer.Exit(2) from None
        chosen = [t for arg in topics or [] for t in arg.split(",") if t.strip()] or None
        stop = threading.Event()
        try:
            with StopOnSignal(stop):  # Ctrl-C / SIGTERM: stop, never from inside the handler
                report = do_play(file, cfg, rate=rate, topics=chosen, wait_s=wait, stop=stop)
        except PlayError as err:
            err_console.print(f"[red]{err}[/red]")
            raise typer.Exit(1) from None
        if not report.subscribers_matched:
            err_console.print(f"[yellow]no subscriber matched within {wait:g} s; "
                              "published anyway[/yellow]")
        state = "interrupted" if report.interrupted else "done"
        typer.echo(
            f"{state}: {report.published} messages, {len(report.per_topic)} topics, "
            f"{report.recorded_s:.3f} s recorded in {report.elapsed_s:.3f} s at rate {rate:g}"
        )
        for topic, n in sorted(report.per_topic.items()):
            typer.echo(f"  {topic}: {n}")

    @bench.command("recording")
    def bench_recording(
        seconds: Annotated[float, typer.Option(help="recorded time to simulate, s")] = 20.0,
        as_json: Annotated[bool, typer.Option("--json", help="machine-readable output")] = False,
    ) -> None:
        """Recorder write rate (decode, route, zstd chunks, checkpoint + fsync every flush_s) and
        recover rate, beside the plain MCAP writer (baseline) and the cell's live message rate."""
        doc = run_recording_bench(seconds)
        if as_json:
            typer.echo(json.dumps(doc, indent=2))
            return
        typer.echo(f"stream: {doc['messages']} messages = {seconds:g} s of a one-estimator cell "
                   f"({doc['live_rate_msg_s']:.0f} msg/s)")
        typer.echo(f"plain MCAP writer (baseline): {doc['baseline_msg_s']:,.0f} msg/s")
        typer.echo(f"recorder core, flush_s {doc['flush_s']:g} s with fsync: "
                   f"{doc['recorder_msg_s']:,.0f} msg/s = {doc['headroom']:.0f}x the live rate, "
                   f"{doc['bytes_per_msg']:.1f} B/msg on disk, {doc['chunks']} chunks")
        typer.echo(f"recover of the killed file: {doc['recover_mb_s']:.1f} MB/s, "
                   f"{doc['recovered']} of {doc['messages']} messages kept "
                   f"(loss bound: the last flush_s)")


def run_recording_bench(seconds: float) -> dict[str, float | int]:
    """Measure now, on this machine (wall clock: a benchmark, not the pipeline)."""
    from loadcomp.proto import loadcomp_pb2 as pb
    from loadcomp.recording.mcapio import RecordingWriter, file_info
    from loadcomp.recording.recorder import Recorder
    from loadcomp.recording.recover import recover as do_recover
    from loadcomp.runtime.config import parse_config
    from loadcomp.runtime.diag import DiagCounters
    from loadcomp.runtime.topics import message_class

    t0 = 1_800_000_000_000_000_000
    stream: list[tuple[str, bytes, int]] = []
    for ms in range(int(seconds * 1000)):
        t = t0 + ms * 1_000_000
        stream.append(("cell1/ft/wrench", pb.Wrench(seq=ms, recv_time_ns=t, force_n=ms * 1e-3,
                                                    fz_n=-ms * 1e-3).SerializeToString(), t))
        stream.append(("cell1/force/diff", pb.Force(seq=ms, recv_time_ns=t, fz_mes_n=ms * 1e-3,
                                                    fz_comp_n=ms * 1e-3).SerializeToString(), t))
        if ms % 4 == 0:
            for topic, msg in (
                ("cell1/robot/pose", pb.Pose(seq=ms, recv_time_ns=t, z_mm=ms * 1e-2)),
                ("cell1/estimate/diff", pb.Estimate(seq=ms, recv_time_ns=t, a_mm_s2=ms * 1.0)),
                ("cell1/sim/truth", pb.Truth(seq=ms, recv_time_ns=t, z_true_mm=ms * 1e-2)),
            ):
                stream.append((topic, msg.SerializeToString(), t))
    cfg = parse_config({"recorder": {"flush_s": 1.0, "fsync": True}})
    with tempfile.TemporaryDirectory(prefix="loadcomp-bench-") as tmp:
        base = Path(tmp) / "baseline.mcap"
        w = RecordingWriter(base)
        start = time.perf_counter()
        for topic, payload, t in stream:
            cls = message_class(topic)
            assert cls is not None
            w.write_raw(topic, cls.DESCRIPTOR, payload, t)
        w.finish()
        baseline_s = time.perf_counter() - start
        rec_time = [0.0]
        out = Path(tmp) / "rec.mcap"
        rec = Recorder(cfg, out, DiagCounters(), wall=lambda: t0, mono=lambda: rec_time[0])
        start = time.perf_counter()
        for topic, payload, t in stream:
            rec_time[0] = (t - t0) / 1e9  # checkpoints every flush_s of recorded time
            rec.on_message(topic, payload)
            rec.tick()
        recorder_s = time.perf_counter() - start
        killed = Path(tmp) / "killed.mcap"
        killed.write_bytes(out.read_bytes())  # the file as a SIGKILL would leave it
        rec.close()
        size = killed.stat().st_size
        start = time.perf_counter()
        report = do_recover(killed)
        recover_s = time.perf_counter() - start
        info = file_info(out)
    n = len(stream)
    live = n / seconds
    return {
        "messages": n, "live_rate_msg_s": live, "flush_s": cfg.recorder.flush_s,
        "baseline_msg_s": n / baseline_s, "recorder_msg_s": n / recorder_s,
        "headroom": n / recorder_s / live, "bytes_per_msg": size / n,
        "chunks": info.chunks, "recover_mb_s": size / 1e6 / recover_s,
        "recovered": report.messages,
    }
