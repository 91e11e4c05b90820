"""The live view of `loadcomp run`, socket-free: it fits an 80-column terminal without cutting a
service name, and start-up connection attempts that resolved are not shown as "last error"."""

from __future__ import annotations

import io
from pathlib import Path

from rich.console import Console

from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.runtime.config import parse_config
from loadcomp.runtime.launcher import Launcher
from loadcomp.runtime.liveview import STARTUP_GRACE_NS, ServiceView, compact

S = 1_000_000_000


def _render(launcher: Launcher, width: int) -> list[str]:
    out = io.StringIO()
    Console(file=out, width=width, force_terminal=False, color_system=None).print(
        launcher.table(width))
    return out.getvalue().splitlines()


def _busy_launcher(tmp_path: Path) -> Launcher:
    cfg = parse_config({"services": {"foxglove_bridge": {"enabled": True}}})
    la = Launcher(cfg, tmp_path / "pipeline.yaml", output=tmp_path / "run.mcap")
    la.up_ns = 0
    for i, name in enumerate(la.services):  # an hour at 7 kHz: 8-digit counters
        d = pb.Diag(service=name, seq=2, source_time_ns=3600 * S, state="ok",
                    received=25_200_000 + i, published=25_199_000, malformed=123_456,
                    gaps=7, dropped=1_234_567)
        if name == "rws_supervisor":
            d.state, d.last_error = "session-limit", "GET rw/rapid/symbol: 503 Service Unavailable"
        la.views[name].update(d, 10 * S)
        la.restarts[name] = i
    la._alive = set(la.services)
    return la


def test_the_table_fits_80_columns_and_names_every_service(tmp_path: Path) -> None:
    la = _busy_launcher(tmp_path)
    lines = _render(la, 80)
    assert max(len(line) for line in lines) <= 80, "\n".join(lines)
    text = "\n".join(lines)
    for name in la.services:  # never "serv…", "foxg…"
        assert any(line.split()[:1] == [name] for line in lines), (name, text)
    header = next(line for line in lines if line.startswith("service"))
    assert "…" not in header and "last error" in header and "state" in header
    assert "session-limit" in text and "GET rw/rap" in text  # the current error, cut to fit
    assert "25.2M" in text or "25M" in text or "1.2M" in text  # compact counters
    wide = "\n".join(_render(la, 160))
    for col in ("msg/s", "recv", "pub", "bad", "gaps", "drops", "rst"):
        assert col in wide  # with room, every column is there
    assert "503 Service Unavailable" in wide


def test_compact_counters_fit_five_characters() -> None:
    for n, text in ((0, "0"), (9999, "9999"), (12_700, "12.7k"), (127_000, "127k"),
                    (3_600_000, "3.6M"), (25_200_000, "25.2M"), (999_999_999, "1000M"),
                    (12 * 10**9, "12.0G")):
        assert compact(n) == text
        assert len(compact(n)) <= 5


def test_a_startup_attempt_that_resolved_is_not_the_last_error() -> None:
    up = 100 * S
    v = ServiceView()
    attempt = "GET rw/rapid/execution: ConnectionError"
    v.update(pb.Diag(source_time_ns=1, state="unreachable", last_error=attempt), 98 * S)
    assert v.shown_error(None) == attempt  # still failing: shown
    v.update(pb.Diag(source_time_ns=2, state="ok", last_error=attempt), 99 * S)
    assert v.shown_error(None) == "" and v.shown_error(up) == ""  # it resolved
    # a periodic diag may tell an error of the start-up only after everything came up
    late = ServiceView()
    late.update(pb.Diag(source_time_ns=1, state="ok", last_error="GET /netftapi2.xml: refused"),
                up + STARTUP_GRACE_NS // 2)
    assert late.shown_error(up) == ""
    # an error of the run itself stays visible after it resolved
    v.update(pb.Diag(source_time_ns=3, state="stale", last_error="EGM stale for 50 ms"),
             up + 10 * S)
    v.update(pb.Diag(source_time_ns=4, state="ok", last_error="EGM stale for 50 ms"),
             up + 11 * S)
    assert v.shown_error(up) == "EGM stale for 50 ms"


def test_an_uncalibrated_run_says_so_in_the_view(tmp_path: Path) -> None:
    la = _busy_launcher(tmp_path)
    la.preflight.uncalibrated = "compensator.gain is the default 1.0"
    text = " ".join(" ".join(_render(la, 80)).split())
    assert "UNCALIBRATED: compensator.gain is the default 1.0" in text
