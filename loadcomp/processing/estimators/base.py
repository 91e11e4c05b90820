r"""The one interface every acceleration estimator implements.

Conventions (all estimators):
- input: position samples ``y`` in mm of the tool's vertical axis, **up positive**, taken every
  ``ts_s`` seconds (EGM: 4 ms); sample times ``t_ns`` in integer nanoseconds (only used by
  estimators that need them; the equations assume the nominal period ``ts_s``);
- output: ``(p_mm, v_mm_s, a_mm_s2)``, the estimate after taking sample k in;
- ``delay_samples``: the estimator's approximate group delay at the compression frequencies, in
  samples (negative or zero for non-causal smoothers); the compensator uses it for delay matching;
- ``causal``: False for smoothers that need future samples (offline replay only);
- ``side_inputs``: streams besides the pose the estimator also takes (``"force"``, ``"accel"``;
  see :mod:`loadcomp.processing.sides`): before it takes pose k it :meth:`~Estimator.observe`\ s
  every sample of them up to the pose's time. Only causal estimators may have side inputs.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
Estimate = tuple[float, float, float]


def require_positive(**values: float) -> None:
    """Raise ValueError naming the first of ``values`` that is not > 0."""
    for name, value in values.items():
        if not value > 0:
            raise ValueError(f"{name} must be > 0, got {value}")


class Estimator(ABC):
    """Streaming estimator fed one sample at a time; ``batch`` gives the same numbers."""

    name: ClassVar[str]
    causal: ClassVar[bool] = True
    side_inputs: ClassVar[tuple[str, ...]] = ()

    def __init__(self, ts_s: float = 0.004) -> None:
        if ts_s <= 0:
            raise ValueError(f"ts_s must be > 0 s, got {ts_s}")
        self.ts_s = float(ts_s)

    @property
    @abstractmethod
    def delay_samples(self) -> float:
        """Approximate lag of the acceleration estimate, in samples."""

    @abstractmethod
    def reset(self) -> None:
        """Forget all samples (start of a new stream)."""

    def observe(self, stream: str, t_ns: int, value: float) -> None:
        """Take one sample of side input ``stream`` (time ``t_ns``; units per
        :mod:`loadcomp.processing.sides`). Only called for the streams in ``side_inputs``."""
        raise NotImplementedError(f"{self.name} takes no side input {stream!r}")

    @abstractmethod
    def update(self, t_ns: int, y_mm: float) -> Estimate:
        """Take sample k (time ``t_ns``, position ``y_mm``) and return the newest estimate."""

    def batch(
        self, t_ns: NDArray[np.int64], y_mm: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Run over whole arrays from a fresh state; same numbers as repeated ``update``.

        Subclasses override this with vectorised code; this default loops.
        """
        self.reset()
        out = np.empty((len(y_mm), 3))
        for k in range(len(y_mm)):
            out[k] = self.update(int(t_ns[k]), float(y_mm[k]))
        self.reset()
        return out[:, 0].copy(), out[:, 1].copy(), out[:, 2].copy()
