"""The estimators ranked on a free-air run: worst step's |mean| peak, best causal per sensor set."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import pytest

from loadcomp.calibration.ranking import describe, recommend, score_free_air
from loadcomp.processing.estimation import EstimatorConfig
from loadcomp.processing.peaks import KGF_N
from loadcomp.proto import loadcomp_pb2 as pb


def _result(peaks: dict[str, list[tuple[int, float]]], causal: dict[str, bool]) -> Any:
    """A stand-in for a NodeResult: free-air peaks (step, N) per estimator (label = name)."""
    return SimpleNamespace(
        settings=SimpleNamespace(estimators=[EstimatorConfig(n, n) for n in peaks]),
        estimates={n: SimpleNamespace(causal=causal[n]) for n in peaks},
        peaks={n: [pb.Peak(estimator=n, step=s, peak_force_n=f, counted=True, free_air=True)
                   for s, f in v] for n, v in peaks.items()})


def test_the_score_is_the_worst_steps_mean_and_the_best_causal_is_deployed() -> None:
    kgf = KGF_N
    res = _result({
        "diff": [(0, 1.0 * kgf), (0, 3.0 * kgf), (1, 0.5 * kgf)],   # step means 2.0, 0.5
        "arm": [(0, 0.3 * kgf), (0, -0.1 * kgf), (1, -0.4 * kgf)],  # 0.1, -0.4
        "rts": [(0, 0.0), (1, 0.01)],                               # best, but not causal
        "accel_kf": [(0, 0.05 * kgf), (1, -0.05 * kgf)],
    }, {"diff": True, "arm": True, "rts": False, "accel_kf": True})
    scores = score_free_air(res)
    assert [s.estimator for s in scores] == ["rts", "accel_kf", "arm", "diff"]
    by = {s.estimator: s for s in scores}
    assert by["diff"].steps_kgf == {0: pytest.approx(2.0), 1: pytest.approx(0.5)}
    assert by["arm"].worst_step_kgf == pytest.approx(0.4)
    assert by["arm"].n == 3 and by["accel_kf"].sensors == "egm+ft+accel"
    # EGM + load cell only: accel_kf cannot be deployed there; with the accelerometer it wins
    assert recommend(scores) == {"egm+ft": "arm", "egm+ft+accel": "accel_kf"}
    assert describe(scores, "cal.mcap")["deploy"]["egm+ft"] == "arm"


def test_without_an_accelerometer_estimator_only_the_egm_set_is_named() -> None:
    res = _result({"diff": [(0, 2.0)], "ldd": [(0, 1.0)]}, {"diff": True, "ldd": True})
    assert recommend(score_free_air(res)) == {"egm+ft": "ldd"}


def test_uncounted_and_spring_peaks_are_not_scored() -> None:
    res = _result({"diff": [(0, 2.0)]}, {"diff": True})
    res.peaks["diff"].append(pb.Peak(step=1, peak_force_n=900.0, counted=True, free_air=False))
    res.peaks["diff"].append(pb.Peak(step=0, peak_force_n=50.0, counted=False, free_air=True))
    (s,) = score_free_air(res)
    assert s.steps_kgf == {0: pytest.approx(2.0 / KGF_N, abs=1e-4)} and s.n == 1
