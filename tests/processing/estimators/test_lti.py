"""Shared LTI machinery: the modal batch runner and the delay helpers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import savgol_coeffs

from loadcomp.processing.estimators._lti import (
    ModalRunner,
    fir_response,
    phase_delay_samples,
    ss_response,
)

from .helpers import scaled_close


def loop(phi: np.ndarray, b: np.ndarray, c: np.ndarray, x0: np.ndarray, u: np.ndarray):
    x = x0.copy()
    out = []
    for uk in u:
        x = phi @ x + (b * uk if b.ndim == 1 else b @ uk)
        out.append(c @ x)
    return np.array(out)


@pytest.mark.parametrize("n", [3, 5])
def test_modal_runner_equals_the_loop(n: int) -> None:
    rng = np.random.default_rng(n)
    q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    phi = 0.95 * q  # stable, complex modes
    b = rng.normal(size=n)
    c = rng.normal(size=(3, n))
    x0 = rng.normal(size=n)
    u = rng.normal(size=500)
    scaled_close(ModalRunner(phi, b, c).run(x0, u), loop(phi, b, c, x0, u), 1e-10)
    bm = rng.normal(size=(n, 2))
    um = rng.normal(size=(300, 2))
    scaled_close(ModalRunner(phi, bm, c).run(x0, um), loop(phi, bm, c, x0, um), 1e-10)


def test_modal_runner_refuses_a_defective_matrix() -> None:
    jordan = np.array([[0.9, 1.0], [0.0, 0.9]])
    with pytest.raises(ValueError, match="ill-conditioned"):
        ModalRunner(jordan, np.ones(2), np.eye(2))


def test_delays() -> None:
    ts = 0.004
    h = fir_response(np.array([1.0, -2.0, 1.0]) / ts**2, 2.5, ts)
    assert phase_delay_samples(h, 2.5, ts) == pytest.approx(1.0, abs=1e-9)
    c = savgol_coeffs(11, 2, deriv=2, delta=ts, use="dot")[::-1]
    assert phase_delay_samples(fir_response(c, 3.0, ts), 3.0, ts) == pytest.approx(5.0)
    # first-order lag x(k) = 0.5 x(k−1) + 0.5 u(k) as a 'position' estimate, deriv 0
    h0 = ss_response(np.array([[0.5]]), np.array([0.5]), np.array([1.0]), 1.0, ts)
    w = 2 * np.pi * 1.0 * ts
    expected = np.angle(1 - 0.5 * np.exp(-1j * w)) / w
    assert phase_delay_samples(h0, 1.0, ts, deriv=0) == pytest.approx(expected)
