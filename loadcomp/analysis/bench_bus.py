"""``loadcomp bench bus``: what one Zenoh stream costs its publisher and its subscriber, per rate.

The live pipeline's CPU (``loadcomp bench pipeline``) is the processing plus the bus: every
stream costs each of its subscribers and its publisher a share of a core whatever the samples
carry. This measures that share alone, so the pipeline's figure can be read against it.

For each rate: a publisher process (``python -m loadcomp.analysis.bench_bus``) puts samples of
``payload_bytes`` on one key at that rate, as the services' :class:`~loadcomp.runtime.bus.Publisher`
does (congestion control BLOCK, not express), paced on the monotonic clock; this process
subscribes as the estimator and the compensator do (:class:`~loadcomp.runtime.bus.Dispatcher`:
a Python handler per sample, here doing nothing). Both are peers with explicit 127.0.0.1
endpoints and multicast scouting off (:func:`~loadcomp.runtime.bus.zenoh_config`). Each side's
CPU (user + system, its whole process: Zenoh's threads included) over the measured window, as a
share of one core and per sample. The rates run one after another in the same run, so they are
each other's baseline.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Sequence
from typing import Any

import zenoh

from loadcomp.runtime.bus import Dispatcher, Received, zenoh_config
from loadcomp.runtime.config_sections import ZenohSettings
from loadcomp.runtime.testbed import free_ports

KEY = "bench/bus"
READY = "listening"
WARMUP_S = 1.0
"""Seconds of streaming before the subscriber's window opens (links up, routes declared)."""


def _peer(listen: list[str], connect: list[str]) -> zenoh.Session:
    return zenoh.open(zenoh_config(ZenohSettings(mode="peer", listen=listen, connect=connect)))


def publish(rate_hz: float, port: int, duration_s: float, payload_bytes: int) -> dict[str, float]:
    """The publisher's side: listen on 127.0.0.1:``port`` (then print :data:`READY`), put
    ``rate_hz`` samples a second for ``duration_s`` once a subscriber matches; its CPU share
    (% of a core) and µs per sample."""
    session = _peer([f"tcp/127.0.0.1:{port}"], [])
    print(READY, flush=True)  # the subscriber may connect now
    try:
        pub = session.declare_publisher(KEY, congestion_control=zenoh.CongestionControl.BLOCK,
                                        express=False)
        deadline = time.monotonic() + 10.0
        while not pub.matching_status and time.monotonic() < deadline:
            time.sleep(0.01)
        payload = bytes(payload_bytes)
        c0, t0, n = time.process_time(), time.monotonic(), 0
        while (now := time.monotonic()) - t0 < duration_s:
            pub.put(payload)
            n += 1
            pause = t0 + n / rate_hz - now
            if pause > 0:
                time.sleep(pause)
        cpu, wall = time.process_time() - c0, time.monotonic() - t0
    finally:
        session.close()
    return {"sent": n, "pub_cpu_pct": 100.0 * cpu / wall, "pub_us_per_sample": cpu / n * 1e6}


def measure(rate_hz: float, duration_s: float, payload_bytes: int) -> dict[str, float]:
    """One rate: a publisher process, this process subscribing; both sides' CPU."""
    port = free_ports(1)[0]
    child = subprocess.Popen(
        [sys.executable, "-m", "loadcomp.analysis.bench_bus", str(rate_hz), str(port),
         str(duration_s + WARMUP_S + 0.5), str(payload_bytes)],
        stdout=subprocess.PIPE, text=True)
    assert child.stdout is not None
    if child.stdout.readline().strip() != READY:
        child.kill()
        raise RuntimeError("the publisher process did not come up")
    count = 0

    def handler(_r: Received) -> None:
        nonlocal count
        count += 1

    session = _peer([], [f"tcp/127.0.0.1:{port}"])
    try:
        sub = Dispatcher(session, [KEY], handler)
        time.sleep(WARMUP_S)
        c0, t0, n0 = time.process_time(), time.monotonic(), count
        time.sleep(duration_s)
        c1, t1, n1 = time.process_time(), time.monotonic(), count
        out, _ = child.communicate(timeout=duration_s + 30.0)
        sub.close()
    finally:
        session.close()
        if child.poll() is None:
            child.kill()
    if child.returncode != 0:
        raise RuntimeError(f"the publisher process failed (exit {child.returncode})")
    got, wall, cpu = n1 - n0, t1 - t0, c1 - c0
    res: dict[str, float] = {"rate_hz": rate_hz, "received_per_s": got / wall,
                             "sub_cpu_pct": 100.0 * cpu / wall,
                             "sub_us_per_sample": cpu / got * 1e6 if got else float("nan")}
    res.update(json.loads(out.strip().splitlines()[-1]))
    return res


def run_bus_bench(rates_hz: Sequence[float] = (100.0, 250.0, 1000.0), duration_s: float = 5.0,
                  payload_bytes: int = 200) -> dict[str, Any]:
    """Every rate in turn (module docstring)."""
    return {"duration_s": duration_s, "payload_bytes": payload_bytes,
            "rates": [measure(r, duration_s, payload_bytes) for r in rates_hz]}


def main(argv: list[str]) -> int:
    rate, port, duration, size = float(argv[0]), int(argv[1]), float(argv[2]), int(argv[3])
    print(json.dumps(publish(rate, port, duration, size)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))


__all__ = ["measure", "publish", "run_bus_bench"]
