"""Smoke run of `loadcomp bench pipeline`: it produces its figures (no timing assertions)."""

from __future__ import annotations

import json
import math

from tests.helpers import loadcomp


def test_bench_pipeline_produces_figures() -> None:
    proc = loadcomp("bench", "pipeline", "--duration", "4", "--json", timeout=180)
    r = json.loads(proc.stdout)
    for key in ("proc_p50_ms", "proc_p99_ms", "proc_max_ms", "offered", "lost", "services"):
        assert key in r, key
    assert r["offered"] > 2000 and r["recorded"] > 2000
    assert not math.isnan(r["proc_p50_ms"]) and r["proc_p50_ms"] > 0
    for svc in ("egm_ingest", "netft_ingest", "estimator", "compensator", "recorder"):
        assert {"cpu_pct", "rss_growth_mb"} <= set(r["services"][svc])
    assert r["hops"]["ingest_wrench"]["n"] > 2000
    # what a user deploys, and loss on every stream (issue 16), the pipeline's CPU (issue 17)
    assert r["estimators"] == ["diff", "ldd", "kf", "harmonic"]
    assert set(r["lost_by_stream"]) == {"pose", "wrench", "estimate", "force+peak"}
    assert r["lost"] == sum(r["lost_by_stream"].values())
    assert set(r["forces_recorded"]) == set(r["estimators"])
    own = sum(v["cpu_pct"] for k, v in r["services"].items() if k not in ("robot_sim", "netft_sim"))
    assert r["pipeline_cpu_pct"] == own
    assert r["targets"]["pipeline_cpu_pct"] == 50.0 and r["rdt_records_per_datagram"] == 1
    assert r["wrenches_per_batch"] > 1  # the wrenches travel in batches on the bus
    assert r["probe_us_per_sample"] > 0 and r["bus_samples_per_s"] > 0  # the same-run baseline
