"""Running several estimators side by side on a pose stream (live service and replay alike)."""

from __future__ import annotations

from dataclasses import dataclass

from loadcomp.config import EstimatorSettings
from loadcomp.estimators import make_estimator
from loadcomp.estimators.base import Estimator
from loadcomp.proto import loadcomp_pb2 as pb


class NonCausalEstimatorError(ValueError):
    """A smoother was configured for the live estimator service."""


@dataclass
class EstimatorBank:
    """Named estimators fed the same poses; yields one :class:`Estimate` per estimator and pose."""

    estimators: dict[str, Estimator]
    delays_s: dict[str, float]

    @classmethod
    def from_settings(cls, st: EstimatorSettings, *, live: bool) -> EstimatorBank:
        ests: dict[str, Estimator] = {}
        delays: dict[str, float] = {}
        for spec in st.estimators:
            est = make_estimator(spec.name, st.ts_s, **spec.params)
            if live and not est.causal:
                raise NonCausalEstimatorError(
                    f"estimator {spec.name!r} is non-causal (it needs future samples): use it in "
                    "`loadcomp replay`, not in the live estimator service"
                )
            ests[spec.label] = est
            d = spec.delay_samples if spec.delay_samples is not None else est.delay_samples
            delays[spec.label] = d * st.ts_s
        return cls(ests, delays)

    @property
    def names(self) -> list[str]:
        return list(self.estimators)

    def delays_ns(self) -> dict[str, int]:
        return {k: round(v * 1e9) for k, v in self.delays_s.items()}

    def update(self, pose: pb.Pose) -> list[pb.Estimate]:
        t = pose.recv_time_ns
        out = []
        for name, est in self.estimators.items():
            p, v, a = est.update(t, pose.z_mm)
            out.append(
                pb.Estimate(
                    estimator=name, seq=pose.seq, source_time_ns=pose.source_time_ns,
                    recv_time_ns=t, p_mm=p, v_mm_s=v, a_mm_s2=a,
                    delay_s=self.delays_s[name], causal=est.causal,
                )
            )
        return out
