"""`loadcomp bench replay` reports its figures (no timing assertion)."""

from __future__ import annotations

import json

from tests.helpers import loadcomp


def test_bench_replay_json_keys() -> None:
    doc = json.loads(loadcomp("bench", "replay", "--json", "--duration-s", "40").stdout)
    assert {"realtime_factor", "estimators", "samples", "wall_s"} <= set(doc)
    assert doc["estimators"] == ["diff", "ldd", "fcfe", "kf"]
    assert doc["samples"]["wrenches"] >= 39_000 and doc["late_forces"] == 0
    assert doc["realtime_factor"] > 0 and doc["realtime_factor_one_process"] > 0
    assert doc["same_output"] is True  # the second reading process changes no byte


def test_bench_bus_counts_what_one_stream_delivers_and_costs() -> None:
    """Two real processes on 127.0.0.1: the subscriber gets the stream at its rate, and both
    sides report a CPU cost (the figures themselves are not asserted)."""
    doc = json.loads(loadcomp("bench", "bus", "--json", "--rates", "50,200",
                              "--duration", "1.5").stdout)
    assert [x["rate_hz"] for x in doc["rates"]] == [50.0, 200.0]
    for x in doc["rates"]:
        assert 0.8 * x["rate_hz"] < x["received_per_s"] < 1.2 * x["rate_hz"]
        assert x["sent"] > x["received_per_s"] * 1.5  # it streamed over the whole window
        assert x["sub_cpu_pct"] > 0 and x["pub_cpu_pct"] > 0
        assert x["sub_us_per_sample"] > 0 and x["pub_us_per_sample"] > 0


def test_bench_bus_refuses_a_rate_that_is_not_one() -> None:
    r = loadcomp("bench", "bus", "--rates", "fast", check=False)
    assert r.returncode != 0 and "not a list of rates" in r.stdout + r.stderr
