"""Several acceleration estimators side by side on one pose stream (live node and replay alike).

Each estimator (see :mod:`loadcomp.processing.estimators`) takes the compliance-corrected tool
position z (mm, up positive) at pose times τ (common timeline, ns) and returns (p mm, v mm/s, a
mm/s²). Its output at τ describes τ − D: D (s) is the matching delay, the estimator's own
``delay_samples`` × Ts unless the configuration overrides it (``delay_samples``, e.g. identified by
``loadcomp identify-delay``). Non-causal smoothers (``rts``) run only over a whole recording (their
``batch``, at the end of a replay); the live services refuse them. Some estimators also take side
inputs (the force, the accelerometer: :mod:`loadcomp.processing.sides`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from loadcomp.processing.estimators import make_estimator
from loadcomp.processing.estimators.base import Estimator
from loadcomp.runtime.config import EstimatorSettings, EstimatorSpec

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def check_estimators(specs: Sequence[EstimatorSpec], *, live: bool = True) -> None:
    """Raise ValueError (naming the field) for an unknown estimator, an unknown parameter, a
    duplicate label, or (``live``) a non-causal estimator."""
    from loadcomp.processing.estimators import ESTIMATORS, estimator_params

    labels = [spec.label for spec in specs]
    for i, spec in enumerate(specs):
        where = f"estimator.estimators[{i}]"
        if spec.name not in ESTIMATORS:
            raise ValueError(f"{where}.name: unknown estimator {spec.name!r}; "
                             f"expected one of {sorted(ESTIMATORS)}")
        if live and not ESTIMATORS[spec.name].causal:
            raise ValueError(f"{where}.name: {spec.name!r} is non-causal (it needs future "
                             "samples); use it in `loadcomp replay`, not in the live pipeline")
        unknown = sorted(set(spec.params) - set(estimator_params(spec.name)))
        if unknown:
            raise ValueError(f"{where}.params: unknown parameter(s) {unknown} for {spec.name!r}; "
                             f"expected some of {sorted(estimator_params(spec.name))}")
    if len(set(labels)) != len(labels):
        raise ValueError(f"estimator.estimators: duplicate names {labels}")


class NonCausalEstimatorError(ValueError):
    """A smoother was configured where only causal estimators can run (live service)."""


@dataclass(frozen=True, slots=True)
class EstimatorConfig:
    """One configured estimator: output ``label``, registry ``name``, params, delay override."""

    label: str
    name: str
    params: tuple[tuple[str, Any], ...] = ()
    delay_samples: float | None = None

    @classmethod
    def from_spec(cls, spec: EstimatorSpec) -> EstimatorConfig:
        return cls(spec.label, spec.name, tuple(sorted(spec.params.items())), spec.delay_samples)

    def build(self, ts_s: float) -> Estimator:
        return make_estimator(self.name, ts_s, **dict(self.params))

    def describe(self) -> dict[str, Any]:
        return {"label": self.label, "name": self.name, "params": dict(self.params),
                "delay_samples": self.delay_samples}


@dataclass
class EstimatorBank:
    """Named estimators fed the same corrected positions."""

    estimators: dict[str, Estimator]
    delays_s: dict[str, float]
    ts_s: float

    @classmethod
    def build(cls, configs: Sequence[EstimatorConfig], ts_s: float, *, live: bool,
              delay_matching: bool = True) -> EstimatorBank:
        ests: dict[str, Estimator] = {}
        delays: dict[str, float] = {}
        for c in configs:
            est = c.build(ts_s)
            if est.side_inputs and not est.causal:
                raise ValueError(f"estimator {c.name!r}: a smoother cannot take side inputs")
            if live and not est.causal:
                raise NonCausalEstimatorError(
                    f"estimator {c.name!r} is non-causal (it needs future samples): use it in "
                    "`loadcomp replay`, not in the live services"
                )
            if c.label in ests:
                raise ValueError(f"duplicate estimator label {c.label!r}")
            ests[c.label] = est
            d = c.delay_samples if c.delay_samples is not None else est.delay_samples
            delays[c.label] = d * ts_s if delay_matching else 0.0
        return cls(ests, delays, ts_s)

    @classmethod
    def from_settings(cls, st: EstimatorSettings, *, live: bool) -> EstimatorBank:
        return cls.build([EstimatorConfig.from_spec(s) for s in st.estimators], st.ts_s, live=live)

    @property
    def names(self) -> list[str]:
        return list(self.estimators)

    def causal(self, name: str) -> bool:
        return bool(self.estimators[name].causal)

    def delays_ns(self) -> dict[str, int]:
        return {k: round(v * 1e9) for k, v in self.delays_s.items()}

    @property
    def side_inputs(self) -> tuple[str, ...]:
        """The side streams (:mod:`loadcomp.processing.sides`) any causal estimator takes."""
        return tuple(sorted({s for e in self.estimators.values() if e.causal
                             for s in e.side_inputs}))


__all__ = ["EstimatorBank", "EstimatorConfig", "NonCausalEstimatorError", "check_estimators"]
