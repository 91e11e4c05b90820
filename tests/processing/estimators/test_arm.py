"""``arm``: the modal-form batch gives the streaming recursion's numbers, whatever the damping."""

from __future__ import annotations

import numpy as np
import pytest

from loadcomp.processing.estimators.arm import ArmModel
from tests.processing.estimators.helpers import scaled_close, time_ns


@pytest.mark.parametrize(("f_hz", "zeta"), [(8.0, 0.2), (0.6, 0.006), (12.0, 0.99999),
                                            (12.0, 1.0), (12.0, 1.00001), (27.0, 3.0)])
def test_batch_equals_the_recursion_over_the_fit_s_range(f_hz: float, zeta: float) -> None:
    """From a barely damped mode to an overdamped one, through the repeated pole at ζ = 1
    (no modal form: the loop), on a compression far from zero (the batch works relative to the
    first sample)."""
    n = 3000
    rng = np.random.default_rng(7)
    y = 300.0 - 25.0 * (1 - np.cos(np.arange(n) * 0.004 * 2 * np.pi * 1.7)) \
        + rng.normal(0.0, 0.01, n)
    t = time_ns(n)
    est = ArmModel(0.004, f_hz, zeta)
    p, v, a = est.batch(t, y)
    stream = np.array([est.update(int(t[k]), float(y[k])) for k in range(n)])
    for i, out in enumerate((p, v, a)):
        scaled_close(out, stream[:, i], 1e-9)
    assert np.max(np.abs(a)) > 1.0  # the mode moves: not a comparison of zeros
