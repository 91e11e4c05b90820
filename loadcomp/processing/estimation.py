"""Several acceleration estimators side by side on one pose stream (live node and replay alike).

Each estimator (see :mod:`loadcomp.processing.estimators`) takes the compliance-corrected tool
position z
(mm, up positive) at pose times τ (common timeline, ns) and returns (p mm, v mm/s, a mm/s²). Its
output at τ describes τ − D: D (s) is the matching delay, the estimator's own ``delay_samples``
× Ts unless the configuration overrides it (``delay_samples``, e.g. identified by
``loadcomp identify-delay``). Non-causal smoothers (``rts``) run only over a whole recording
(:meth:`EstimatorBank.batch_outputs`); the live services refuse them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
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

    def update(self, t_ns: int, z_mm: float) -> list[tuple[str, float, float, float]]:
        """Feed one corrected position to every causal estimator: [(name, p, v, a)]."""
        return [(name, *est.update(t_ns, z_mm)) for name, est in self.estimators.items()
                if est.causal]

    def batch_outputs(self, t_ns: IntArray, z_mm: FloatArray, *, jobs: int = 1
                      ) -> Mapping[str, tuple[FloatArray, FloatArray, FloatArray]]:
        """(p, v, a) arrays per estimator over a whole recording.

        Causal estimators run their streaming ``update`` sample by sample (the live code itself,
        so the numbers are those of the live service); non-causal ones their ``batch``. With
        ``jobs`` > 1 and long inputs the estimators run in that many forked processes (the same
        code on the same inputs: the same numbers).
        """
        names = list(self.estimators)
        if jobs > 1 and len(names) > 1 and len(t_ns) * len(names) > PARALLEL_MIN_UPDATES:
            import multiprocessing as mp

            global _FORK_ARGS
            _FORK_ARGS = (self, t_ns, z_mm)
            try:
                with mp.get_context("fork").Pool(min(jobs, len(names))) as pool:
                    res = pool.map(_run_one, names)
            finally:
                _FORK_ARGS = None
            return dict(zip(names, res, strict=True))
        return {name: self._run(name, t_ns, z_mm) for name in names}

    def _run(self, name: str, t_ns: IntArray, z_mm: FloatArray
             ) -> tuple[FloatArray, FloatArray, FloatArray]:
        est = self.estimators[name]
        if not est.causal:
            p, v, a = est.batch(t_ns, z_mm)
            return np.asarray(p, float), np.asarray(v, float), np.asarray(a, float)
        ts = t_ns.tolist()
        zs = z_mm.tolist()
        est.reset()
        upd = est.update
        res = np.array([upd(t, z) for t, z in zip(ts, zs, strict=True)], dtype=np.float64)
        res = res.reshape(len(ts), 3)
        est.reset()
        return res[:, 0].copy(), res[:, 1].copy(), res[:, 2].copy()


PARALLEL_MIN_UPDATES = 1_000_000
"""Below this many estimator updates the estimators run in-process."""
_FORK_ARGS: tuple[EstimatorBank, IntArray, FloatArray] | None = None


def _run_one(name: str) -> tuple[FloatArray, FloatArray, FloatArray]:
    assert _FORK_ARGS is not None
    bank, t, z = _FORK_ARGS
    return bank._run(name, t, z)


__all__ = ["EstimatorBank", "EstimatorConfig", "NonCausalEstimatorError", "check_estimators"]
