"""Which estimator to deploy, measured on the calibration procedure's free-air run.

In free air nothing touches the tool, so the compensated force at the bottom of each
compression (the free-air peak, :mod:`loadcomp.processing.peak_stage`) is the estimator's
acceleration error times the tool mass. The calibration procedure covers the cell's working
range of depths and rates (on the simulated cell :data:`loadcomp.sim.cases.CALIBRATION_STEPS`),
so one replay of its recording through every estimator, with the delays just fitted, measures
each one over that range — on the cell itself, with nothing but its own streams.

Score of an estimator: its worst step, the largest |mean peak deviation| (kgf) over the
procedure's steps (the campaign's per-case figure, :func:`loadcomp.processing.peaks.summarize`).
The recommendation per sensor set (EGM + load cell; with the tool accelerometer) is the causal
estimator with the smallest score. It is in-sample for ``arm``, whose mode is fitted on the same
recording; the campaign and its generalisation cases check the choice on separate runs. An
estimator tuned to one rate (``harmonic``) is run at the rate it was configured with on every
step, as it would be deployed for the whole range.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from typing import Any

from loadcomp.processing.estimators import EGM_FT, EGM_FT_ACCEL, sensors
from loadcomp.processing.offline import NodeResult
from loadcomp.processing.peaks import summarize


@dataclass(frozen=True)
class EstimatorScore:
    """One estimator over the free-air run: mean peak deviation per step (kgf, compensated −
    zero; up the tool's acceleration under-estimated) and the worst |mean| of them."""

    estimator: str
    causal: bool
    sensors: str
    steps_kgf: dict[int, float]
    n: int

    @property
    def worst_step_kgf(self) -> float | None:
        return max((abs(v) for v in self.steps_kgf.values()), default=None)


def score_free_air(res: NodeResult) -> list[EstimatorScore]:
    """Every estimator of ``res`` (a replay of the free-air run), best first (unscored last)."""
    out = []
    for label, peaks in res.peaks.items():
        by_step: dict[int, list[float]] = defaultdict(list)
        for p in peaks:
            if p.counted and p.free_air:
                by_step[p.step].append(p.peak_force_n)
        steps = {}
        for step, values in sorted(by_step.items()):
            mean = summarize(values, [0.0] * len(values), free_air=True).mean_dev_kgf
            assert mean is not None
            steps[step] = round(mean, 4)
        name = next(e.name for e in res.settings.estimators if e.label == label)
        out.append(EstimatorScore(label, bool(res.estimates[label].causal), sensors(name), steps,
                                  sum(map(len, by_step.values()))))
    return sorted(out, key=lambda s: (s.worst_step_kgf is None, s.worst_step_kgf or 0.0))


def recommend(scores: list[EstimatorScore]) -> dict[str, str]:
    """The best causal estimator per sensor set (``egm+ft``; ``egm+ft+accel`` may also use the
    load cell and the pose alone), for the sets any scored estimator needs."""
    best: dict[str, str] = {}
    for want in (EGM_FT, EGM_FT_ACCEL):
        usable = [s for s in scores if s.causal and s.worst_step_kgf is not None
                  and (s.sensors == EGM_FT or want == EGM_FT_ACCEL)]
        if usable and (want == EGM_FT or any(s.sensors == want for s in usable)):
            best[want] = min(usable, key=lambda s: s.worst_step_kgf or 0.0).estimator
    return best


def describe(scores: list[EstimatorScore], source: str = "") -> dict[str, Any]:
    """The ranking as the calibration file's provenance keeps it."""
    return {
        "recording": source,
        "fit": "replay with the fitted delays; per procedure step (0: its first row), mean "
               "compensated force at the bottom (free air: zero expected), kgf; score: the "
               "worst step's |mean|",
        "deploy": recommend(scores),
        "worst_step_kgf": {s.estimator: s.worst_step_kgf for s in scores},
        "steps_kgf": {s.estimator: s.steps_kgf for s in scores},
    }


__all__ = ["EstimatorScore", "describe", "recommend", "score_free_air"]
