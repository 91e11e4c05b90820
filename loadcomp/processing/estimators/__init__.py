"""Acceleration estimators from EGM position samples, and their registry.

Every estimator implements :class:`~loadcomp.processing.estimators.base.Estimator` (see there for
units and
conventions). Published (the simulation study): ``diff``, ``ldd``, ``fcfe``, ``kf``. Beyond it:
``kf_ss`` (steady-state Kalman gain), ``savgol`` (causal Savitzky–Golay), ``harmonic``
(sliding least-squares fit of the compression harmonics at ``rate_cpm``), ``harmonic_kf``
(Kalman filter on the same periodic model), ``arm`` (the tool behind the identified arm mode,
model-based), ``accel_kf`` (Kalman filter fusing the EGM with the tool accelerometer, side input
``accel``), ``accel_kfl`` (the same filter read a fixed hold behind the pose: the same lag at
every pose, whatever the newest reading's age) and ``rts`` (non-causal RTS smoother over the ``kf``
model, offline replay only). Usage::

    est = make_estimator("savgol", ts_s=0.004, window=21)
    p_mm, v_mm_s, a_mm_s2 = est.update(t_ns, y_mm)        # per sample, or
    p, v, a = est.batch(t_ns_array, y_mm_array)           # whole arrays, same numbers
"""

from __future__ import annotations

import inspect
from typing import Any

from loadcomp.processing.estimators.accel_kf import AccelKalman, AccelKalmanHeld
from loadcomp.processing.estimators.arm import ArmModel
from loadcomp.processing.estimators.base import Estimate, Estimator, FloatArray
from loadcomp.processing.estimators.diff import Diff
from loadcomp.processing.estimators.fcfe import FastCurveFitting
from loadcomp.processing.estimators.harmonic import HarmonicFit
from loadcomp.processing.estimators.harmonic_kf import HarmonicKalman
from loadcomp.processing.estimators.kf import KalmanFilterCA
from loadcomp.processing.estimators.kf_ss import SteadyStateKalmanCA
from loadcomp.processing.estimators.ldd import LinearDoubleDifferentiator
from loadcomp.processing.estimators.rts import RtsSmoother
from loadcomp.processing.estimators.savgol import SavitzkyGolay

ESTIMATORS: dict[str, type[Estimator]] = {
    cls.name: cls
    for cls in (
        Diff,
        LinearDoubleDifferentiator,
        FastCurveFitting,
        KalmanFilterCA,
        SteadyStateKalmanCA,
        SavitzkyGolay,
        HarmonicFit,
        HarmonicKalman,
        RtsSmoother,
        ArmModel,
        AccelKalman,
        AccelKalmanHeld,
    )
}

#: The four estimators of the published simulation study.
PUBLISHED: tuple[str, ...] = ("diff", "ldd", "fcfe", "kf")

EGM_FT, EGM_FT_ACCEL = "egm+ft", "egm+ft+accel"
"""The sensor sets an estimator can need: the robot's pose and the load cell; plus the tool
accelerometer."""


def sensors(name: str) -> str:
    """The sensor set estimator ``name`` needs (:data:`EGM_FT` or :data:`EGM_FT_ACCEL`)."""
    return EGM_FT_ACCEL if "accel" in _lookup(name).side_inputs else EGM_FT


def estimator_names(causal_only: bool = False) -> list[str]:
    """Registered names, in registry order (published first); only causal ones if asked."""
    return [n for n, cls in ESTIMATORS.items() if cls.causal or not causal_only]


def estimator_params(name: str) -> dict[str, Any]:
    """Constructor parameters of estimator ``name`` (besides ``ts_s``) with their defaults."""
    cls = _lookup(name)
    sig = inspect.signature(cls.__init__)
    return {
        p.name: p.default
        for p in sig.parameters.values()
        if p.name not in ("self", "ts_s") and p.kind is inspect.Parameter.POSITIONAL_OR_KEYWORD
    }


def _lookup(name: str) -> type[Estimator]:
    try:
        return ESTIMATORS[name]
    except KeyError:
        raise ValueError(
            f"unknown estimator {name!r}; known: {', '.join(estimator_names())}"
        ) from None


def make_estimator(name: str, ts_s: float = 0.004, **params: Any) -> Estimator:
    """A fresh estimator ``name`` with sample period ``ts_s`` (s) and constructor ``params``.

    Raises ValueError for an unknown name (listing the known ones) or parameter (listing the
    estimator's parameters), or for an invalid value.
    """
    cls = _lookup(name)
    valid = estimator_params(name)
    bad = sorted(set(params) - set(valid))
    if bad:
        listed = ", ".join(f"{k}={v!r}" for k, v in valid.items()) or "none"
        raise ValueError(
            f"unknown parameter(s) {', '.join(bad)} for estimator {name!r}; "
            f"its parameters (defaults): {listed}"
        )
    return cls(ts_s, **params)


__all__ = [
    "EGM_FT",
    "EGM_FT_ACCEL",
    "ESTIMATORS",
    "PUBLISHED",
    "Estimate",
    "Estimator",
    "FloatArray",
    "estimator_names",
    "estimator_params",
    "make_estimator",
    "sensors",
]
