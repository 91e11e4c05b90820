"""recorder: every ``<cell>/**`` message → one MCAP file (protobuf, schemas embedded).

``log_time`` = the message's own ``recv_time_ns`` (host receive time of the sample it describes),
``publish_time`` = when the recorder got it. Bounded queue (drops are counted, the live path never
waits for the disk); the file is finished on SIGTERM/SIGINT.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

from loadcomp.config import PipelineConfig
from loadcomp.mcapio import RecordingWriter
from loadcomp.service import Service, run_service, service_argparser, wall_ns
from loadcomp.supervision import run_id_for
from loadcomp.topics import message_class

log = logging.getLogger("loadcomp")

QUEUE_MAX = 200_000


def default_output(cfg: PipelineConfig, now_ns: int) -> Path:
    return cfg.recorder.directory / f"{run_id_for(now_ns, cfg.cell)}.mcap"


def body(svc: Service) -> None:
    cfg = svc.cfg
    out = Path(svc.args.output) if svc.args.output else default_output(cfg, wall_ns())
    out.parent.mkdir(parents=True, exist_ok=True)
    writer = RecordingWriter(out, compression=cfg.recorder.compression, chunk_size=cfg.recorder.chunk_size)
    writer.metadata("pipeline", {"config_json": cfg.model_dump_json(), "recorder_output": str(out)})
    inbox = svc.inbox(["**"], maxsize=QUEUE_MAX)
    log.info("recording to %s", out)
    svc.ready()
    per_topic: dict[str, int] = {}
    next_flush = time.monotonic() + cfg.recorder.flush_s
    try:
        while True:
            r = inbox.get(timeout=0.1)
            if r is None:
                if svc.stopping:
                    break
            else:
                cls = message_class(r.key)
                if cls is None:
                    svc.diag.rejected += 1
                else:
                    try:
                        msg = cls.FromString(r.payload)
                        log_time = msg.recv_time_ns  # type: ignore[attr-defined]
                        writer.write_raw(r.key, cls.DESCRIPTOR, r.payload, log_time, wall_ns())
                        svc.diag.received += 1
                        per_topic[r.key] = per_topic.get(r.key, 0) + 1
                    except Exception as err:  # noqa: BLE001 - count, never crash
                        svc.diag.malformed += 1
                        svc.diag.error(f"{r.key}: {err}")
            if time.monotonic() >= next_flush:
                writer.flush()
                next_flush = time.monotonic() + cfg.recorder.flush_s
            svc.diag.dropped = inbox.dropped
            svc.diag.extra["queue"] = inbox.qsize()
            svc.publish_diag()
    finally:
        inbox.close()
        writer.finish()
        log.info("finished %s: %d messages", out, writer.messages)


def parser() -> argparse.ArgumentParser:
    p = service_argparser("recorder")
    p.add_argument("--output", default=None, help="MCAP file to write (default: under recorder.directory)")
    return p


def main(argv: list[str] | None = None) -> int:
    return run_service("recorder", body, argv, parser())


if __name__ == "__main__":
    sys.exit(main())
