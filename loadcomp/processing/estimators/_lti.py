"""Shared linear machinery for the estimators (helpers, not an estimator).

Most estimators here are, after their start-up, linear time-invariant (LTI) systems driven by the
position samples::

    x(k) = Φ·x(k−1) + B·u(k)          (state, dimension n)
    o(k) = C·x(k)                      (outputs, e.g. [p, v, a])

Their streaming ``update`` is unrolled scalar arithmetic; their ``batch`` uses :class:`ModalRunner`,
which diagonalises Φ = V·Λ·V⁻¹ and runs every mode z_i(k) = λ_i·z_i(k−1) + (V⁻¹B u(k))_i as a
first-order ``scipy.signal.lfilter`` (complex for a conjugate pair, of which only one is run), so a
whole recording costs a few C loops instead of one Python call per sample.

Frequency responses and delays: :func:`ss_response` evaluates H(e^{jωTs}) of such a system and
:func:`phase_delay_samples` turns the acceleration response into a lag in samples relative to the
ideal double differentiator (jω)².
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

#: Frequency at which the causal estimators' ``delay_samples`` is evaluated (Hz): the geometric
#: middle of the compression acceleration band (f and 2f for 80–120 cpm span 1.33–4 Hz).
DELAY_REF_HZ = 2.5

#: Largest condition number of the eigenvector matrix accepted for the modal batch run.
MAX_MODAL_COND = 1e8


class ModalRunner:
    """Vectorised run of ``x(k) = Φ x(k−1) + B u(k)``, returning ``o(k) = C x(k)``.

    Parameters
    ----------
    phi : (n, n) array
        State transition Φ (must be diagonalisable with a well-conditioned V).
    b : (n,) or (n, m) array
        Input matrix B (a vector for scalar input u).
    c : (q, n) array
        Output matrix C.

    Raises
    ------
    ValueError
        If the eigenvector matrix is ill-conditioned (cond > ``MAX_MODAL_COND``); use a loop then.
    """

    def __init__(self, phi: FloatArray, b: FloatArray, c: FloatArray) -> None:
        phi = np.asarray(phi, dtype=float)
        b2 = np.asarray(b, dtype=float)
        if b2.ndim == 1:
            b2 = b2[:, None]
        c = np.atleast_2d(np.asarray(c, dtype=float))
        lam, v = np.linalg.eig(phi)
        cond = float(np.linalg.cond(v))
        if not np.isfinite(cond) or cond > MAX_MODAL_COND:
            raise ValueError(f"modal form ill-conditioned (cond(V) = {cond:.3g})")
        vinv = np.linalg.inv(v)
        self.n_states = phi.shape[0]
        self.n_out = c.shape[0]
        self.n_in = b2.shape[1]
        # keep one mode of each conjugate pair (imag > 0) and every real one
        keep = [i for i in range(len(lam)) if lam[i].imag >= 0.0]
        self._lam = lam[keep]
        self._real = np.array([lam[i].imag == 0.0 for i in keep])
        self._bm = (vinv @ b2)[keep]  # (modes, m): input weights of each mode
        self._vinv = vinv[keep]  # (modes, n): initial state -> initial mode value
        scale = np.where(self._real, 1.0, 2.0)
        self._cm = (c @ v)[:, keep] * scale  # (q, modes): output weights, x2 for a pair
        # the same as real columns matching run()'s rows: Re(c·z) = Re c·Re z − Im c·Im z
        cols = []
        for i in range(len(keep)):
            cols.append(self._cm[:, i].real)
            if not self._real[i]:
                cols.append(-self._cm[:, i].imag)
        self._cr = np.column_stack(cols)

    def modes(self) -> tuple[list[complex], list[complex], list[list[complex]]]:
        """Mode poles λ_i, scalar-input weights (V⁻¹b)_i and output weights, as Python numbers.

        For a streaming loop: z_i ← λ_i·z_i + w_i·u, o_j = Re Σ_i c_ji·z_i (pairs already ×2).
        """
        lam = [complex(v) for v in self._lam]
        win = [complex(v) for v in self._bm[:, 0]]
        cout = [[complex(v) for v in row] for row in self._cm]
        return lam, win, cout

    def run(self, x_init: FloatArray, u: FloatArray) -> FloatArray:
        """Outputs o(0..N−1) for inputs u(0..N−1) (shape (N,) or (N, m)) starting from
        x(−1) = ``x_init``. Returns an (N, q) array (a transposed view of :meth:`run_rows`)."""
        u2 = np.asarray(u, dtype=float)
        rows = u2[None, :] if u2.ndim == 1 else u2.T
        return self.run_rows(x_init, rows).T

    def run_rows(self, x_init: FloatArray, u_rows: FloatArray) -> FloatArray:
        """As :meth:`run` with inputs as rows, shape (m, N); returns outputs as rows (q, N)."""
        from scipy.signal import lfilter  # deferred: scipy.signal takes ~1 s to import

        ur = np.asarray(u_rows, dtype=float)
        if ur.ndim == 1:
            ur = ur[None, :]
        n = ur.shape[1]
        if n == 0:
            return np.zeros((self.n_out, 0))
        z0 = self._vinv @ np.asarray(x_init, dtype=float)
        u1 = ur[0] if self.n_in == 1 else None
        zr = np.empty((self._cr.shape[1], n))  # Re z, Im z of each complex mode; z of a real one
        row = 0
        for i, lam in enumerate(self._lam):
            bi = self._bm[i]
            if u1 is not None:
                wr = u1 * float(bi[0].real)
                wi = u1 * float(bi[0].imag)
            else:
                wr = bi.real @ ur
                wi = bi.imag @ ur
            if self._real[i]:
                lr = float(lam.real)
                zr[row] = lfilter([1.0], [1.0, -lr], wr, zi=[lr * float(z0[i].real)])[0]
                row += 1
            else:
                # complex input with a unit numerator: lfilter's fast path
                zc = lfilter([1.0], [1.0, -lam], wr + 1j * wi, zi=[lam * z0[i]])[0]
                zr[row] = zc.real
                zr[row + 1] = zc.imag
                row += 2
        out: FloatArray = self._cr @ zr  # o = Re(C·Z)
        return out


def ss_response(phi: FloatArray, b: FloatArray, c: FloatArray, f_hz: float, ts_s: float) -> complex:
    """Frequency response of ``x(k) = Φ x(k−1) + b u(k)``, ``o = c·x`` at ``f_hz``.

    H(z) = c·(I − Φ z⁻¹)⁻¹·b evaluated at z = e^{jωTs}.
    """
    n = phi.shape[0]
    zinv = np.exp(-2j * np.pi * f_hz * ts_s)
    x = np.linalg.solve(np.eye(n) - phi * zinv, np.asarray(b, dtype=complex))
    return complex(np.asarray(c) @ x)


ACC_ROW = np.array([0.0, 0.0, 1.0])
"""The acceleration row c of a [p, v, a] state."""


def state_delay_samples(phi: FloatArray, b: FloatArray, ts_s: float,
                        f_hz: float = DELAY_REF_HZ, c: FloatArray = ACC_ROW) -> float:
    """``delay_samples`` of a state-space estimator ``x(k) = Φ x(k−1) + b y(k)``: the phase
    delay (samples) at ``f_hz`` of its acceleration output ``c·x`` (default: the â of a
    [p, v, a] state, at :data:`DELAY_REF_HZ`)."""
    return phase_delay_samples(ss_response(phi, b, c, f_hz, ts_s), f_hz, ts_s)


def fir_response(coeffs: FloatArray, f_hz: float, ts_s: float) -> complex:
    """Frequency response of the FIR o(k) = Σ_n coeffs[n]·u(k−n) at ``f_hz``."""
    n = np.arange(len(coeffs))
    return complex(np.sum(np.asarray(coeffs) * np.exp(-2j * np.pi * f_hz * ts_s * n)))


def phase_delay_samples(h: complex, f_hz: float, ts_s: float, deriv: int = 2) -> float:
    """Lag (samples) of a derivative estimate with response ``h`` against the ideal (jω)^deriv.

    delay = −arg(H / (jω)^deriv) / (ω·Ts)
    """
    w = 2.0 * np.pi * f_hz
    ratio = h / (1j * w) ** deriv
    return float(-np.angle(ratio) / (w * ts_s))


def steady_state_gain(
    a: FloatArray, c: FloatArray, q: FloatArray, r: float
) -> tuple[FloatArray, FloatArray]:
    """Steady-state Kalman gain K and prior covariance P⁻ (predict-then-update form).

    P⁻ solves the DARE  P = A P Aᵀ − A P Cᵀ (C P Cᵀ + R)⁻¹ C P Aᵀ + Q
    (``scipy.linalg.solve_discrete_are(Aᵀ, Cᵀ, Q, R)``); K = P⁻Cᵀ (C P⁻ Cᵀ + R)⁻¹.
    """
    from scipy.linalg import solve_discrete_are  # deferred (import time)

    c2 = np.atleast_2d(c)
    p = solve_discrete_are(a.T, c2.T, q, np.array([[r]]))
    p = 0.5 * (p + p.T)
    s = float((c2 @ p @ c2.T)[0, 0]) + r
    k = (p @ c2.T)[:, 0] / s
    return k, p
