"""``kf``: constant-acceleration Kalman filter with time-varying covariance (published)."""

from __future__ import annotations

from functools import lru_cache
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from loadcomp.processing.estimators._lti import ModalRunner, state_delay_samples
from loadcomp.processing.estimators.base import (
    Estimate,
    Estimator,
    FloatArray,
    require_positive,
)

#: Relative change of the gain below which the covariance recursion counts as converged.
GAIN_CONVERGENCE_RTOL = 1e-14
#: Safety cap on the number of covariance steps computed.
MAX_GAIN_STEPS = 200_000


def ca_model(
    ts_s: float, j_max_mm_s3: float, k_sigma: float, dy_mm: float
) -> tuple[FloatArray, FloatArray, FloatArray, float]:
    """Constant-acceleration model matrices (A, C, Q, R) of the published filter.

    A = [[1, Ts, Ts²/2], [0, 1, Ts], [0, 0, 1]], C = [1, 0, 0], G = [Ts²/2, Ts, 1]ᵀ,
    Q = G·Gᵀ·σw² with σw = Ts·j_max/K (mm/s², the acceleration change per sample),
    R = Δy²/12 (mm², quantisation noise of a Δy-step position).
    """
    ts = ts_s
    a = np.array([[1.0, ts, ts * ts / 2.0], [0.0, 1.0, ts], [0.0, 0.0, 1.0]])
    c = np.array([[1.0, 0.0, 0.0]])
    g = np.array([[ts * ts / 2.0], [ts], [1.0]])
    sigma_w = ts * j_max_mm_s3 / k_sigma
    q = (g @ g.T) * sigma_w**2
    r = dy_mm**2 / 12.0
    return a, c, q, r


def closed_loop(a: FloatArray, gain: tuple[float, float, float]
                ) -> tuple[FloatArray, FloatArray]:
    """(Φ, K) of a fixed-gain CA filter x(k) = Φ x(k−1) + K y(k): Φ = (I − K C) A,
    C = [1, 0, 0]."""
    k = np.array(gain)
    return (np.eye(3) - np.outer(k, [1.0, 0.0, 0.0])) @ a, k


def initial_covariance(r: float, p0_vel_mm_s: float, p0_acc_mm_s2: float) -> FloatArray:
    """P0 = diag(R, σv0², σa0²): position known to the measurement noise, v and a uncertain."""
    return np.diag([r, p0_vel_mm_s**2, p0_acc_mm_s2**2])


@lru_cache(maxsize=64)
def gain_sequence(
    ts_s: float,
    j_max_mm_s3: float,
    k_sigma: float,
    dy_mm: float,
    p0_vel_mm_s: float,
    p0_acc_mm_s2: float,
) -> tuple[tuple[tuple[float, float, float], ...], FloatArray, FloatArray]:
    """Kalman gains K(1), K(2), … of the time-varying filter, until they converge.

    The covariance recursion does not depend on the data, so it is computed once (cached) with
    exactly filterpy's formulas::

        P⁻ = A P Aᵀ + Q;  S = C P⁻ Cᵀ + R;  K = P⁻ Cᵀ S⁻¹
        P  = (I − K C) P⁻ (I − K C)ᵀ + K R Kᵀ            (Joseph form)

    Stops at the first step whose gain changes by ≤ ``GAIN_CONVERGENCE_RTOL`` (relative, every
    component); that last gain is the steady-state gain used from then on.

    Returns (gains as tuples, posterior covariances P(0..n) as an (n+1, 3, 3) array, priors
    P⁻(1..n) as an (n, 3, 3) array).
    """
    a, c, q, r = ca_model(ts_s, j_max_mm_s3, k_sigma, dy_mm)
    p = initial_covariance(r, p0_vel_mm_s, p0_acc_mm_s2)
    eye = np.eye(3)
    rm = np.array([[r]])
    gains: list[tuple[float, float, float]] = []
    posts = [p.copy()]
    priors = []
    prev: FloatArray | None = None
    for _ in range(MAX_GAIN_STEPS):
        p = np.dot(np.dot(a, p), a.T) + q
        priors.append(p.copy())
        pht = np.dot(p, c.T)
        s = np.dot(c, pht) + rm
        k = np.dot(pht, np.linalg.inv(s))
        ikh = eye - np.dot(k, c)
        p = np.dot(np.dot(ikh, p), ikh.T) + np.dot(np.dot(k, rm), k.T)
        posts.append(p.copy())
        kv = k[:, 0]
        gains.append((float(kv[0]), float(kv[1]), float(kv[2])))
        if prev is not None and np.all(np.abs(kv - prev) <= GAIN_CONVERGENCE_RTOL * np.abs(kv)):
            break
        prev = kv
    return tuple(gains), np.array(posts), np.array(priors)


class KalmanFilterCA(Estimator):
    r"""Kalman filter on a constant-acceleration (white-jerk) model, time-varying covariance.

    State x = [p (mm), v (mm/s), a (mm/s²)], measurement y = C·x + noise::

        x⁻(k) = A·x(k−1)                    A = [[1, Ts, Ts²/2], [0, 1, Ts], [0, 0, 1]]
        P⁻(k) = A·P(k−1)·Aᵀ + Q             Q = G·Gᵀ·σw²,  G = [Ts²/2, Ts, 1]ᵀ
        K(k)  = P⁻Cᵀ (C P⁻ Cᵀ + R)⁻¹        C = [1, 0, 0], R = Δy²/12
        x(k)  = x⁻(k) + K(k)·(y(k) − C·x⁻(k))
        P(k)  = (I − K C) P⁻ (I − K C)ᵀ + K R Kᵀ

    σw = Ts·j_max/K_sigma (published: j_max = 17000 mm/s³, K_sigma = 3), Δy = 0.2 mm.
    Initialisation: the first sample gives x(0) = [y(0), 0, 0] with
    P(0) = diag(R, p0_vel², p0_acc²) (defaults 100 mm/s and 1000 mm/s²: a robot at rest);
    predict + update from sample 1 on. ``update`` returns the posterior x(k).

    The gain sequence does not depend on the data: it is computed once per parameter set
    (:func:`gain_sequence`, filterpy's formulas) until it converges to the steady state, so the
    per-sample work is the 3-state predict/correct in scalar arithmetic, and ``batch`` runs the
    converged (LTI) part in modal form. ``delay_samples``: phase delay of â at 2.5 Hz in steady
    state, 10.6 samples with the published (low-bandwidth) tuning: 10.4 at DC, 11.1 at 4 Hz,
    where the amplitude is also 1.2 % low. The gain converges in 172 samples.
    """

    name: ClassVar[str] = "kf"
    warmup_samples: ClassVar[int] = 1
    __slots__ = (
        "_a",
        "_gains",
        "_h",
        "_k",
        "_kss",
        "_ng",
        "_p",
        "_v",
        "dy_mm",
        "j_max_mm_s3",
        "k_sigma",
        "p0_acc_mm_s2",
        "p0_vel_mm_s",
    )

    def __init__(
        self,
        ts_s: float = 0.004,
        j_max_mm_s3: float = 17000.0,
        k_sigma: float = 3.0,
        dy_mm: float = 0.2,
        p0_vel_mm_s: float = 100.0,
        p0_acc_mm_s2: float = 1000.0,
    ) -> None:
        super().__init__(ts_s)
        require_positive(j_max_mm_s3=j_max_mm_s3, k_sigma=k_sigma, dy_mm=dy_mm)
        self.j_max_mm_s3 = float(j_max_mm_s3)
        self.k_sigma = float(k_sigma)
        self.dy_mm = float(dy_mm)
        self.p0_vel_mm_s = float(p0_vel_mm_s)
        self.p0_acc_mm_s2 = float(p0_acc_mm_s2)
        self._gains = self._gain_table()[0]
        self._ng = len(self._gains)
        self._kss = self._gains[-1]
        self._h = self.ts_s * self.ts_s / 2.0
        self.reset()

    def _gain_table(
        self,
    ) -> tuple[tuple[tuple[float, float, float], ...], FloatArray, FloatArray]:
        return gain_sequence(
            self.ts_s,
            self.j_max_mm_s3,
            self.k_sigma,
            self.dy_mm,
            self.p0_vel_mm_s,
            self.p0_acc_mm_s2,
        )

    def matrices(self) -> tuple[FloatArray, FloatArray, FloatArray, float]:
        """(A, C, Q, R) of the model."""
        return ca_model(self.ts_s, self.j_max_mm_s3, self.k_sigma, self.dy_mm)

    def initial_covariance(self) -> FloatArray:
        """P(0) used at the first sample."""
        return initial_covariance(self.matrices()[3], self.p0_vel_mm_s, self.p0_acc_mm_s2)

    @property
    def steady_state_gain(self) -> tuple[float, float, float]:
        """The converged gain K (used from sample ``len(gains)`` on)."""
        return self._kss

    @property
    def gains(self) -> tuple[tuple[float, float, float], ...]:
        """Gains K(1), K(2), … until convergence."""
        return self._gains

    @property
    def delay_samples(self) -> float:
        return state_delay_samples(*closed_loop(self.matrices()[0], self._kss), self.ts_s)

    def reset(self) -> None:
        self._k = 0
        self._p = 0.0
        self._v = 0.0
        self._a = 0.0

    def update(self, t_ns: int, y_mm: float) -> Estimate:
        k = self._k
        if k >= self._ng:
            k0, k1, k2 = self._kss
        elif k == 0:
            self._p = y_mm
            self._v = 0.0
            self._a = 0.0
            self._k = 1
            return y_mm, 0.0, 0.0
        else:
            k0, k1, k2 = self._gains[k - 1]
            self._k = k + 1
        ts = self.ts_s
        v = self._v
        a = self._a
        pp = self._p + ts * v + self._h * a  # x⁻ = A x
        vp = v + ts * a
        e = y_mm - pp  # innovation y − C x⁻
        self._p = p = pp + k0 * e
        self._v = v = vp + k1 * e
        self._a = a = a + k2 * e
        return p, v, a

    def batch_rows(self, y_mm: FloatArray) -> FloatArray:
        """Posterior states of the whole array as rows (3, N): p, v, a (see :meth:`batch`)."""
        self.reset()
        y = np.asarray(y_mm, dtype=float)
        n = len(y)
        out = np.empty((3, n))
        # time-varying part (samples 0 .. ng−1): the streaming code itself
        m = min(n, self._ng)
        for i in range(m):
            out[:, i] = self.update(0, float(y[i]))
        if n > m:
            # converged part: x(k) = Φ x(k−1) + K y(k), run on y − y0 for conditioning
            y0 = float(y[0])
            phi, kss = closed_loop(self.matrices()[0], self._kss)
            x_init = out[:, m - 1] - np.array([y0, 0.0, 0.0])
            out[:, m:] = ModalRunner(phi, kss, np.eye(3)).run_rows(x_init, y[m:] - y0)
            out[0, m:] += y0
        self.reset()
        return out

    def batch(
        self, t_ns: NDArray[np.int64], y_mm: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        out = self.batch_rows(y_mm)
        return out[0], out[1], out[2]
