"""``loadcomp bench replay``: replay throughput over a long recording (figures, not a test).

Synthesises a session with the offline simulator (:mod:`loadcomp.analysis.simulate`; TA22, 50 mm,
100 cpm, as many compressions as fill ``duration_s``, default one hour: 0.9 M poses, 3.6 M
wrenches) on the pipeline ``cfg`` — the command's ``--config``, by default the shipped pipeline:
its calibration file and its 1 s wait bound, which makes the replay's windows 0.5 s (a bare
configuration's 200 ms bound makes them 0.1 s, and the replay ≈ 17 % slower: 30× against 36×
over 600 s, in one state) —, writes its raw streams to an MCAP file, then times
:func:`loadcomp.recording.replay.replay` on it with the given estimators (default the four
published ones: diff, ldd, fcfe, kf), twice: in one process (the same run's baseline) and with
the file read in a second process and the replay written in a third (``parallel``), whose
outputs must be the same bytes. The real-time factor is the recording's duration over the
replay's wall time. The wall clock is read here only, around the replays; never inside them.
"""

from __future__ import annotations

import hashlib
import math
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from loadcomp.processing.estimation import EstimatorConfig
from loadcomp.processing.estimators import PUBLISHED
from loadcomp.runtime.config import PipelineConfig
from loadcomp.runtime.redaction import recorded_config_json


def synthesize(path: str | Path, duration_s: float, cfg: PipelineConfig, *, seed: int = 1
               ) -> dict[str, int]:
    """Write the raw streams of a simulated session of about ``duration_s`` seconds."""
    from loadcomp.analysis.simulate import simulate_session
    from loadcomp.recording.mcapio import RecordingWriter
    from loadcomp.recording.writing import SessionWriter
    from loadcomp.sim.params import CellParams, cell_params, with_sim

    base = cell_params(cfg)
    overhead = base.idle_before_s + base.settle_s + base.approach_s + base.contact_dwell_s \
        + base.retract_s + base.idle_after_s
    count = max(1, math.ceil((duration_s - overhead) / 0.6))
    params = CellParams.model_validate({**base.model_dump(), "seed": seed, "test_object": "TA22",
                                        "procedure": [{"depth_mm": 50, "rate_cpm": 100,
                                                       "count": count}]})
    sess = simulate_session(params, cfg)
    with RecordingWriter(path) as w:
        w.metadata("pipeline", {"config_json": recorded_config_json(with_sim(cfg, params)),
                                "recorder_output": str(path)})
        SessionWriter(w, cfg.cell).write(sess.raw, [])
    counts: dict[str, int] = {}
    for r in sess.raw:
        rel = r.topic.split("/", 1)[-1]
        counts[rel] = counts.get(rel, 0) + 1
    return counts


def run_bench(cfg: PipelineConfig, *, duration_s: float = 3600.0,
              estimators: Sequence[str] = PUBLISHED, input_path: str | Path | None = None,
              progress: Callable[[str, float], None] | None = None) -> dict[str, Any]:
    """Synthesise (unless ``input_path``) and time one replay; the figures as a dict."""
    from loadcomp.recording.replay import replay

    with tempfile.TemporaryDirectory(prefix="loadcomp-bench-") as tmp:
        src = Path(input_path) if input_path is not None else Path(tmp) / "session.mcap"
        t_syn = 0.0
        if input_path is None:
            if progress is not None:
                progress("synthesising the recording", 0.0)
            t0 = time.perf_counter()
            synthesize(src, duration_s, cfg)
            t_syn = time.perf_counter() - t0
        ests = [EstimatorConfig(n, n) for n in estimators]
        walls: dict[bool, float] = {}
        digests: dict[bool, str] = {}
        for parallel in (False, True):  # the one-process replay is the same run's baseline
            if progress is not None:
                progress("replaying" + (" (reading and writing in two more processes)"
                                        if parallel else ""),
                         0.0)
            out = Path(tmp) / f"replayed-{int(parallel)}.mcap"
            t0 = time.perf_counter()
            res = replay(src, out, estimators=ests, parallel=parallel)
            walls[parallel] = time.perf_counter() - t0
            digests[parallel] = hashlib.sha256(out.read_bytes()).hexdigest()
            size_out = out.stat().st_size
            out.unlink()
        size_in = src.stat().st_size
    wall = walls[True]
    return {
        "realtime_factor": res.duration_s / wall if wall > 0 else math.inf,
        "realtime_factor_one_process": res.duration_s / walls[False],
        "same_output": digests[True] == digests[False],
        "wall_one_process_s": walls[False],
        "estimators": list(estimators),
        "samples": {"poses": res.samples["poses"], "wrenches": res.samples["wrenches"]},
        "wall_s": wall,
        "duration_s": res.duration_s,
        "synthesis_s": t_syn,
        "bytes": {"input": size_in, "output": size_out},
        "late_forces": res.late_forces,
        # what the recording was made with: the replay's windows are half the wait bound
        "bound_ms": cfg.compensator.bound_ms,
        "calibration": (None if cfg.compensator.calibration is None
                        else str(cfg.compensator.calibration)),
    }


__all__ = ["run_bench", "synthesize"]
