"""netft_ingest takes the box's settings from its page, re-reads it, and refuses a stream that
runs at another rate than the page says — naming it on ``ft/config``.

netft_sim streams at 1 kHz; the ingest reads a page we serve (and change) ourselves. The page says
1 kHz: records flow, ``ft/config`` says 1 kHz, measured 1 kHz. The page switches to 500 Hz: within
a poll the ingest takes it (a new session), ``ft/config`` says 500 Hz, measured 1 kHz,
``rate_mismatch``; the records, 7 ft ticks apart instead of 14, are implausible (``clock``) — at
most the first of each restarted session, which has no predecessor to be judged by, gets through.
The page switches back: the stream flows again.
"""

from __future__ import annotations

import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import pytest
import yaml

from loadcomp.protocols.netft_xml import NetFtCalibration, render_netftapi2
from tests.services.cellproc import Cell

pytestmark = pytest.mark.slow


def _page_server(rate: dict[str, int]) -> ThreadingHTTPServer:
    class Page(BaseHTTPRequestHandler):
        def log_message(self, format: str, *args: object) -> None:  # noqa: A002
            return

        def do_GET(self) -> None:  # noqa: N802
            cal = NetFtCalibration(100_000, 100_000, rdt_rate_hz=rate["hz"], filter_index=7,
                                   max_rating=(3300.0,) * 3 + (300.0,) * 3)
            body = render_netftapi2(cal).encode()
            self.send_response(200)
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

    server = ThreadingHTTPServer(("127.0.0.1", 0), Page)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server


def test_page_changes_are_taken_and_a_stream_at_another_rate_is_refused(tmp_path: Path) -> None:
    rate = {"hz": 1000}
    server = _page_server(rate)
    cell = Cell(tmp_path, sim={"idle_before_s": 60.0}, netft_ingest={"page_poll_s": 0.2})
    ingest_cfg = dict(cell.dict, netft={**cell.dict["netft"], "http_port": server.server_port})
    path = tmp_path / "ingest.yaml"
    path.write_text(yaml.safe_dump(ingest_cfg))
    wkey, ckey = cell.key("ft", "wrench"), cell.key("ft", "config")
    try:
        w = cell.watch("ft/wrench", "ft/config", "diag/netft_ingest")
        cell.start("netft_sim", "--epoch-ns", str(time.time_ns()))
        cell.start("netft_ingest", config=path)
        w.wait_for(ckey, lambda c: c.rdt_rate_hz == 1000 and abs(c.measured_rate_hz - 1000) < 1
                   and not c.rate_mismatch, timeout=10)
        w.wait_for(wkey, lambda m: m.seq > 500, timeout=5)

        rate["hz"] = 500
        c = w.wait_for(ckey, lambda c: c.rdt_rate_hz == 500 and c.rate_mismatch, timeout=5,
                       new=True)
        assert abs(c.measured_rate_hz - 1000) < 1  # what the box really streams
        session = c.session
        time.sleep(1.0)
        refused = [m for m in w.msgs(wkey) if m.session >= session]
        d = w.wait_for(cell.key("diag", "netft_ingest"),
                       lambda d: d.extra["implausible_clock"] > 500, timeout=5)
        assert "the stream runs at 1000.0 Hz, the box's page says 500 Hz" in d.last_error
        per_session: dict[int, int] = {}
        for m in refused:
            per_session[m.session] = per_session.get(m.session, 0) + 1
        assert max(per_session.values(), default=0) <= 1  # only a session's first record

        rate["hz"] = 1000
        back = w.wait_for(ckey, lambda c: c.rdt_rate_hz == 1000 and not c.rate_mismatch,
                          timeout=5, new=True)
        w.wait_for(wkey, lambda m: m.session >= back.session and m.seq > 300, timeout=5)
    finally:
        cell.close()
        server.shutdown()
        server.server_close()
