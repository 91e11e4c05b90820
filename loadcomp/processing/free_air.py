"""The free-air reference: each stream's mean peak error in a free-air run of a motion.

In free air the contact force is zero, so a compensated peak there is the estimator's own error
at the bottom of the stroke, F_comp = F_mes + m·â = m·(â − a_tool) (N; compression positive,
a up positive), measured by the load cell alone. Most of it belongs to the motion (the depth and
rate the robot's program runs), not to the object under the tool, so a test of the same motion
is corrected by subtracting it, per stream: ``peak − mean_dev`` for each peak, or
``mean − mean_dev`` for a test's mean deviation (:func:`less_reference`), the U95s combined as
independent runs' (:func:`combined_u95`). The uncompensated force ("none") gets the same
treatment: its free-air mean is −m·a_tool at the bottom, the inertia itself.

A :class:`FreeAirReference` is the table of one such free-air recording, per motion (a procedure
step's programmed depth and rate): the file ``loadcomp free-air-reference FREE.mcap --out F``
writes, ``peaks.free_air_reference:`` names, and the peak stage applies live. A peak of a motion
the table lacks is not corrected: the reference must come from the same program.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from loadcomp.processing.peaks import KGF_N, PeakSummary
from loadcomp.runtime.files import read_text

RAW = "none"
"""The key of the uncompensated force in a reference's table."""
DEPTH_MATCH_MM = 0.5
"""Two programmed depths closer than this are the same motion, mm (RAPID sets them in mm)."""
RATE_MATCH_CPM = 0.5
"""Two programmed rates closer than this are the same motion, compressions per minute."""


def less_reference(value_n: float, ref_dev_n: float) -> float:
    """A peak force, or a mean peak deviation, less the reference run's mean deviation, N: the
    one formula of this correction (live per peak, in reports and in campaign rows)."""
    return value_n - ref_dev_n


def combined_u95(u95_n: float, ref_u95_n: float) -> float:
    """The U95 of a corrected mean: the test's and the reference's, independent runs, N."""
    return math.hypot(u95_n, ref_u95_n)


def with_reference_u95(s: PeakSummary, ref_u95_n: float, tolerance_kgf: float) -> PeakSummary:
    """The summary of corrected peaks with the reference's U95 combined into its own (the
    guarded verdict again)."""
    if s.u95_n is None or s.mean_dev_n is None:
        return s
    u95 = combined_u95(s.u95_n, ref_u95_n)
    return replace(s, u95_n=u95, u95_kgf=u95 / KGF_N,
                   passed_guarded=abs(s.mean_dev_n) + u95 <= tolerance_kgf * KGF_N)


@dataclass(frozen=True)
class MotionReference:
    """One motion of a free-air run: per stream (estimator label, or :data:`RAW`) the mean peak
    deviation and its U95 over the counted compressions, N."""

    depth_mm: float
    rate_cpm: float
    peaks: int
    mean_dev_n: Mapping[str, float]
    u95_n: Mapping[str, float]

    def same_motion(self, depth_mm: float, rate_cpm: float) -> bool:
        return (abs(self.depth_mm - depth_mm) < DEPTH_MATCH_MM
                and abs(self.rate_cpm - rate_cpm) < RATE_MATCH_CPM)

    @property
    def label(self) -> str:
        return motion_label(self.depth_mm, self.rate_cpm)


def motion_label(depth_mm: float, rate_cpm: float) -> str:
    return f"{depth_mm:g} mm / {rate_cpm:g} cpm"


Motions = Sequence[tuple[int, float, float]]
"""A run's programmed motions: (host ns of the test state, depth mm, rate cpm) of its running
states, in time order (:func:`loadcomp.recording.reading.recorded_motions`)."""


def motion_at(motions: Motions, t_ns: int) -> tuple[float, float] | None:
    """The programmed (depth mm, rate cpm) at host time ``t_ns``: the newest running state's at
    or before it (the peak stage's rule for a cycle's step); None before the first."""
    i = bisect_right([m[0] for m in motions], t_ns)
    return None if i == 0 else (motions[i - 1][1], motions[i - 1][2])


@dataclass(frozen=True)
class FreeAirReference:
    """A free-air run's table (see the module docstring); ``source``: the recording it was
    computed from (its path and sha256)."""

    source: str
    motions: tuple[MotionReference, ...]

    def find(self, depth_mm: float, rate_cpm: float) -> MotionReference | None:
        """The reference of this motion; None when the run had none."""
        return next((m for m in self.motions if m.same_motion(depth_mm, rate_cpm)), None)

    def entry(self, stream: str, depth_mm: float, rate_cpm: float
              ) -> tuple[float, float] | None:
        """(mean deviation, U95) of ``stream`` in this motion's reference, N; None when the
        table lacks the motion or the stream."""
        m = self.find(depth_mm, rate_cpm)
        if m is None or stream not in m.mean_dev_n:
            return None
        return m.mean_dev_n[stream], m.u95_n[stream]

    def corrected(self, stream: str, depth_mm: float, rate_cpm: float, peak_n: float
                  ) -> float | None:
        """``peak_n`` (N) of ``stream`` less its mean deviation in this motion's reference; None
        when the table lacks the motion or the stream."""
        e = self.entry(stream, depth_mm, rate_cpm)
        return None if e is None else less_reference(peak_n, e[0])

    def only(self, streams: set[str]) -> FreeAirReference:
        """This table for ``streams`` alone (and the uncompensated force): the others stay as
        measured (an estimator whose free-air error is not the motion's, e.g. one that models
        the arm under the contact force, is better left uncorrected)."""
        keep = streams | {RAW}
        return replace(self, motions=tuple(
            replace(m, mean_dev_n={k: v for k, v in m.mean_dev_n.items() if k in keep},
                    u95_n={k: v for k, v in m.u95_n.items() if k in keep})
            for m in self.motions))

    @property
    def streams(self) -> set[str]:
        """Every stream some motion of the table has."""
        return {k for m in self.motions for k in m.mean_dev_n}

    def describe(self) -> dict[str, Any]:
        """JSON- and YAML-able (the reference file's content; recordings' ``node`` record)."""
        return {"source": self.source,
                "motions": [{"depth_mm": m.depth_mm, "rate_cpm": m.rate_cpm, "peaks": m.peaks,
                             "mean_dev_n": dict(sorted(m.mean_dev_n.items())),
                             "u95_n": dict(sorted(m.u95_n.items()))} for m in self.motions]}

    @classmethod
    def from_description(cls, d: Mapping[str, Any]) -> FreeAirReference:
        """Inverse of :meth:`describe`; ValueError (what is wrong) when ``d`` is not one."""
        try:
            motions = tuple(
                MotionReference(float(m["depth_mm"]), float(m["rate_cpm"]), int(m["peaks"]),
                                {str(k): float(v) for k, v in m["mean_dev_n"].items()},
                                {str(k): float(v) for k, v in m["u95_n"].items()})
                for m in d["motions"])
            return cls(str(d["source"]), motions)
        except (KeyError, TypeError, AttributeError, ValueError) as err:
            raise ValueError(f"not a free-air reference ({type(err).__name__}: {err})") from None

    def dump(self, path: Path) -> None:
        """Write the reference file (YAML) at ``path``."""
        import yaml

        head = ("# loadcomp free-air reference (loadcomp free-air-reference): per motion, each "
                "stream's mean peak\n# deviation in free air and its U95, N; "
                "peaks.free_air_reference: in pipeline.yaml names this file\n")
        path.write_text(head + yaml.safe_dump(self.describe(), sort_keys=False))


def parse_free_air_reference(text: str, source: str) -> FreeAirReference:
    """A reference file's content (the file, or a recording's copy of it); ValueError naming
    ``source`` when it is not one."""
    import yaml

    try:
        data = yaml.safe_load(text)
        if not isinstance(data, dict):
            raise ValueError("not a mapping")
        return FreeAirReference.from_description(data)
    except (yaml.YAMLError, ValueError) as err:
        raise ValueError(f"{source}: {err}") from None


def load_free_air_reference(path: Path) -> FreeAirReference:
    """A reference file; ValueError naming the file when it is not one."""
    return parse_free_air_reference(read_text(path, "free-air reference"), str(path))


__all__ = ["DEPTH_MATCH_MM", "RATE_MATCH_CPM", "RAW", "FreeAirReference", "MotionReference",
           "Motions", "combined_u95", "less_reference", "load_free_air_reference", "motion_at",
           "motion_label", "parse_free_air_reference", "with_reference_u95"]
