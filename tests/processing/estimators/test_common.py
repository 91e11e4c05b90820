"""Properties every registered estimator has: streaming = batch, reset, translation."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from loadcomp.processing.estimators import (
    ESTIMATORS,
    estimator_names,
    estimator_params,
    make_estimator,
)

from .helpers import TS, scaled_close, time_ns

CAUSAL = estimator_names(causal_only=True)


def stream(name: str, t_ns: np.ndarray, y: np.ndarray) -> np.ndarray:
    est = make_estimator(name)
    return np.array([est.update(int(t), float(v)) for t, v in zip(t_ns, y, strict=True)])


@pytest.mark.parametrize("name", CAUSAL)
def test_streaming_equals_batch(
    name: str, noisy_compression: tuple[np.ndarray, np.ndarray], close: Callable[..., None]
) -> None:
    t_ns, y = noisy_compression
    s = stream(name, t_ns, y)
    p, v, a = make_estimator(name).batch(t_ns, y)
    for i, out in enumerate((p, v, a)):
        close(s[:, i], out, 1e-9)


@pytest.mark.parametrize("name", CAUSAL)
@settings(max_examples=15, deadline=None)
@given(
    ys=st.lists(
        st.floats(min_value=-200.0, max_value=200.0, allow_nan=False), min_size=0, max_size=80
    )
)
def test_streaming_equals_batch_on_arbitrary_input(name: str, ys: list[float]) -> None:
    y = np.array(ys, dtype=float)
    t_ns = time_ns(len(y))
    s = stream(name, t_ns, y).reshape(-1, 3)
    p, v, a = make_estimator(name).batch(t_ns, y)
    for i, out in enumerate((p, v, a)):
        assert len(out) == len(y)
        scaled_close(s[:, i], out, 1e-9)


@pytest.mark.parametrize("name", CAUSAL)
def test_reset_and_batch_start_fresh(
    name: str, noisy_compression: tuple[np.ndarray, np.ndarray]
) -> None:
    t_ns, y = noisy_compression
    est = make_estimator(name)
    first = [est.update(int(t), float(v)) for t, v in zip(t_ns[:300], y[:300], strict=True)]
    b1 = est.batch(t_ns, y)  # batch ignores (and clears) the streaming state
    est.reset()
    again = [est.update(int(t), float(v)) for t, v in zip(t_ns[:300], y[:300], strict=True)]
    assert first == again
    b2 = est.batch(t_ns, y)
    for x1, x2 in zip(b1, b2, strict=True):
        np.testing.assert_array_equal(x1, x2)


@pytest.mark.parametrize("name", list(ESTIMATORS))
def test_translation_shifts_only_position(
    name: str, noisy_compression: tuple[np.ndarray, np.ndarray], close: Callable[..., None]
) -> None:
    t_ns, y = noisy_compression
    est = make_estimator(name)
    p0, v0, a0 = est.batch(t_ns, y)
    p1, v1, a1 = est.batch(t_ns, y - 812.5)
    close(p1 + 812.5, p0, 1e-12)
    close(v1, v0, 1e-9)
    close(a1, a0, 1e-9)


@pytest.mark.parametrize("name", list(ESTIMATORS))
def test_empty_batch(name: str) -> None:
    out = make_estimator(name).batch(np.zeros(0, dtype=np.int64), np.zeros(0))
    assert [len(x) for x in out] == [0, 0, 0]


@pytest.mark.parametrize("name", [n for n, c in ESTIMATORS.items()
                                  if n != "arm" and not c.side_inputs])
def test_delay_samples_is_the_measured_phase_lag(name: str) -> None:
    """On a steady sinusoid at the reference frequency, â lags the true a by delay_samples
    (not ``arm``: it models the tool behind the arm, whose lag is the plant's, its own test; nor
    the estimators with side inputs: with them, tests/processing/test_accel.py)."""
    f = 2.5
    params = {"rate_cpm": 60.0 * f} if "rate_cpm" in estimator_params(name) else {}
    est = make_estimator(name, **params)
    n = 6000
    t = np.arange(n) * TS
    w = 2.0 * math.pi * f
    y = 10.0 * np.cos(w * t)
    _, _, a = est.batch(time_ns(n), y)
    sl = slice(2000, 5000)  # steady state, away from the ends (the smoother sees both)
    # a ≈ C·cos(w t) + S·sin(w t); the truth is −10 w² cos(w t)
    basis = np.column_stack([np.cos(w * t[sl]), np.sin(w * t[sl])])
    c, s = np.linalg.lstsq(basis, a[sl], rcond=None)[0]
    phase = math.atan2(s, c) - math.pi  # of the estimate relative to the true a
    phase = (phase + math.pi) % (2 * math.pi) - math.pi
    measured = phase / (w * TS)
    assert measured == pytest.approx(est.delay_samples, abs=0.02)
