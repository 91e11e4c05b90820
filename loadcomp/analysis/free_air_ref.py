"""A free-air reference run of each test motion: its table from a recording, and the campaign's.

The correction itself (each stream's peaks less its mean peak deviation in a free-air run of the
same motion, U95s combined) is :mod:`loadcomp.processing.free_air`, applied live by the peak
stage and in reports. Here: the reference's table from a free-air recording
(:func:`reference_from_recording`, what ``loadcomp free-air-reference`` writes), and the
campaign's form (``loadcomp campaign --free-air-reference``): for each depth and rate of its
cases, the free-air case of that motion simulated with a seed of its own
(:data:`REFERENCE_SEED` + i, never a case's) and run through the same node; each case's row
again, with method :data:`METHOD`, the deviation less the reference's mean for that estimator and
its U95 combined with the reference's (independent runs). A free-air case corrected by a
free-air run of its own motion is ≈ 0 by construction; the spring cases are the test.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from loadcomp.analysis.report import peaks_from_forces, read_peaks
from loadcomp.processing.free_air import (
    RAW,
    FreeAirReference,
    MotionReference,
    combined_u95,
    less_reference,
    load_free_air_reference,
    motion_at,
)
from loadcomp.processing.peaks import KGF_N, summarize
from loadcomp.recording.reading import recorded_motions
from loadcomp.sim import case_name, case_params

METHOD = "loadcomp+free-air-ref"
REFERENCE_SEED = 2000
"""First seed of the reference runs (the campaign's cases use 1…, its calibration 1000…)."""


def reference_case(case: str) -> str:
    """The free-air case with ``case``'s motion (depth, rate, count)."""
    step = case_params(case).procedure[0]
    return case_name("free", step.depth_mm, step.rate_cpm, step.count)


def reference_cases(cases: Sequence[str]) -> list[str]:
    """The distinct reference runs ``cases`` need, in their first case's order."""
    return list(dict.fromkeys(reference_case(c) for c in cases))


def reference_from_recording(path: str | Path) -> FreeAirReference:
    """The free-air reference table of a free-air recording: per programmed motion, each
    stream's mean peak deviation and U95 over its counted compressions (N); ValueError when a
    counted peak is not in free air or the run has none."""
    peaks = read_peaks(path)
    if not any(peaks.values()):
        peaks = peaks_from_forces(path)
    motions = recorded_motions(path)
    groups: dict[tuple[float, float], dict[str, list[tuple[float, float]]]] = {}
    for name, lst in peaks.items():
        for p in lst:
            if not p.counted or not p.HasField("reference_force_n"):
                continue
            if not p.free_air:
                raise ValueError(f"{path}: not a free-air run (its peaks have a reference "
                                 f"force of {p.reference_force_n:.1f} N)")
            m = motion_at(motions, p.time_ns)
            if m is None:
                continue
            g = groups.setdefault(m, {})
            g.setdefault(name, []).append((p.peak_force_n, p.reference_force_n))
            g.setdefault(f"{RAW} {name}", []).append((p.raw_peak_force_n, p.reference_force_n))
    if not groups:
        raise ValueError(f"{path}: no counted free-air peak with a programmed motion")
    out = []
    for (depth, rate), streams in groups.items():
        # the raw peak is in every estimator's message: the one with the most counted (report)
        raws = [k for k in streams if k.startswith(f"{RAW} ")]
        streams[RAW] = max((streams.pop(k) for k in raws), key=len)
        mean, u95 = {}, {}
        for name, vr in streams.items():
            s = summarize([v for v, _ in vr], [r for _, r in vr], free_air=True)
            assert s.mean_dev_n is not None and s.u95_n is not None
            mean[name], u95[name] = s.mean_dev_n, s.u95_n
        out.append(MotionReference(depth, rate, len(streams[RAW]), mean, u95))
    digest = hashlib.sha256(Path(path).read_bytes()).hexdigest()
    return FreeAirReference(f"{path} sha256:{digest}", tuple(out))


def read_free_air_reference(path: str | Path) -> FreeAirReference:
    """A reference file (``.yaml``/``.yml``, :func:`~loadcomp.processing.free_air.
    load_free_air_reference`) or a free-air recording's table (:func:`reference_from_recording`)."""
    p = Path(path)
    if p.suffix in (".yaml", ".yml"):
        return load_free_air_reference(p)
    return reference_from_recording(p)


def corrected_rows(rows: Sequence[dict[str, Any]], reference: Sequence[dict[str, Any]],
                   tolerance_kgf: float) -> list[dict[str, Any]]:
    """Each case row with all corrections on (``correction`` None) again, less the mean
    deviation of the same estimator in the reference run of its motion (rows of
    :mod:`loadcomp.analysis.campaign`); rows whose reference has no counted peak are left out."""
    ref = {(r["case"], r["estimator"]): r for r in reference
           if r["correction"] is None and r["mean_dev_n"] is not None}
    out = []
    for r in rows:
        b = ref.get((reference_case(r["case"]), r["estimator"]))
        if r["correction"] is not None or r["mean_dev_n"] is None or b is None:
            continue
        dev = less_reference(r["mean_dev_n"], b["mean_dev_n"])
        u95_n = combined_u95(r["u95_kgf"] * KGF_N, b["u95_kgf"] * KGF_N)
        out.append({**r, "mean_dev_n": dev, "mean_dev_kgf": dev / KGF_N, "mean_dev_pct": None,
                    "u95_kgf": u95_n / KGF_N, "max_abs_dev_kgf": None,
                    "pass": abs(dev / KGF_N) <= tolerance_kgf, "method": METHOD,
                    "reference_run": b["case"], "reference_dev_kgf": b["mean_dev_kgf"]})
    return out


def print_reference(rows: Sequence[dict[str, Any]], cases: Sequence[str],
                    estimators: Sequence[str], best: str, tolerance_kgf: float,
                    console: Any) -> None:
    """The corrected rows as a table (case × estimator, kgf) and the required target's verdict
    for ``best`` (the best causal estimator among them)."""
    from rich.table import Table

    idx = {(r["case"], r["estimator"]): r for r in rows}
    t = Table(title="With a free-air reference run of each motion (the same depth and rate, "
                    "its own seed): mean peak deviation less the reference's, kgf",
              caption=f"✓: |mean| ≤ {tolerance_kgf:g} kgf; free air corrected by free air: "
                      "≈ 0 by construction")
    t.add_column("case")
    t.add_column("reference run")
    for e in estimators:
        t.add_column("uncompensated" if e == "none" else e, justify="right")
    for c in cases:
        cells = []
        for e in estimators:
            r = idx.get((c, e))
            cells.append("—" if r is None else
                         f"{r['mean_dev_kgf']:+.3f} {'✓' if r['pass'] else '✗'}")
        t.add_row(c, reference_case(c), *cells)
    console.print(t)
    mine = [r for r in rows if r["estimator"] == best]
    met = all(abs(r["mean_dev_kgf"]) <= (0.2 if r["free_air"] else 0.4) for r in mine)
    worst = max((abs(r["mean_dev_kgf"]) for r in mine), default=math.nan)
    console.print(f"with a free-air reference run, target (best causal ≤ 0.4 kgf everywhere, "
                  f"≤ 0.2 kgf in free air): {'met' if met else 'NOT met'} — best causal "
                  f"estimator {best}, worst case |mean| {worst:.3f} kgf")

__all__ = ["METHOD", "REFERENCE_SEED", "corrected_rows", "print_reference",
           "read_free_air_reference", "reference_case", "reference_cases",
           "reference_from_recording"]
