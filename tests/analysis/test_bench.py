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
