"""``rts``: Rauch–Tung–Striebel fixed-interval smoother over the ``kf`` model (offline only)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from loadcomp.processing.estimators._lti import DELAY_REF_HZ, ModalRunner, phase_delay_samples
from loadcomp.processing.estimators.base import Estimate, Estimator, FloatArray
from loadcomp.processing.estimators.kf import KalmanFilterCA, ca_model, closed_loop, gain_sequence


class RtsSmoother(Estimator):
    r"""Zero-lag smoother: the ``kf`` forward pass, then the RTS backward pass over the recording.

    Forward: :class:`~loadcomp.processing.estimators.kf.KalmanFilterCA` (same model and parameters)
    gives
    x(k|k), P(k|k) and P⁻(k+1) = A P(k|k) Aᵀ + Q. Backward, k = N−2 … 0::

        J(k)   = P(k|k) Aᵀ P⁻(k+1)⁻¹
        x(k|N) = x(k|k) + J(k)·(x(k+1|N) − A x(k|k)),     x(N−1|N) = x(N−1|N−1)

    (filterpy's ``rts_smoother``). The covariances do not depend on the data and converge, so J
    is constant past the forward gain's convergence; that part runs in modal form and only the
    start-up samples loop.

    Non-causal (``causal = False``): every estimate uses the whole recording, so it is for
    offline replay only. ``batch`` works; ``update`` raises NotImplementedError (a streaming
    call cannot know the future). In steady state it is the non-causal Wiener smoother of the
    model, symmetric in time; but the model's a(k) is the acceleration held over the step
    k−1 → k (G = [Ts²/2, Ts, 1]ᵀ), i.e. the true one at k − ½, so the reported acceleration is
    interpolated to the sample instant (4-point cubic midpoint, (−â(k−1) + 9â(k) + 9â(k+1) −
    â(k+2))/16; 2-point at the ends). ``delay_samples`` (phase delay at 2.5 Hz) is then 0.

    Default j_max = 2·10⁵ mm/s³ (σw = 267 mm/s² per sample, about the largest jerk of an
    80 mm, 120 cpm compression), not ``kf``'s 17 000: a smoother has no lag to trade, and a low
    j_max would flatten the peaks. Δy = 0.2 mm as ``kf``.
    """

    name: ClassVar[str] = "rts"
    causal: ClassVar[bool] = False
    warmup_samples: ClassVar[int] = 0
    __slots__ = ("_kf", "dy_mm", "j_max_mm_s3", "k_sigma", "p0_acc_mm_s2", "p0_vel_mm_s")

    def __init__(
        self,
        ts_s: float = 0.004,
        j_max_mm_s3: float = 2.0e5,
        k_sigma: float = 3.0,
        dy_mm: float = 0.2,
        p0_vel_mm_s: float = 100.0,
        p0_acc_mm_s2: float = 1000.0,
    ) -> None:
        super().__init__(ts_s)
        self._kf = KalmanFilterCA(ts_s, j_max_mm_s3, k_sigma, dy_mm, p0_vel_mm_s, p0_acc_mm_s2)
        self.j_max_mm_s3 = self._kf.j_max_mm_s3
        self.k_sigma = self._kf.k_sigma
        self.dy_mm = self._kf.dy_mm
        self.p0_vel_mm_s = self._kf.p0_vel_mm_s
        self.p0_acc_mm_s2 = self._kf.p0_acc_mm_s2

    @property
    def delay_samples(self) -> float:
        """Phase delay of â at 2.5 Hz of the steady-state smoother (≈ 0.5, see class doc).

        Steady state: Xs(z) = (I − z·J)⁻¹·(I − J·A)·Xf(z), Xf(z) = (I − Φ·z⁻¹)⁻¹·K·Y(z).
        """
        a = ca_model(self.ts_s, self.j_max_mm_s3, self.k_sigma, self.dy_mm)[0]
        j_ss = self.smoother_gains()[1]
        phi, k = closed_loop(a, self._kf.steady_state_gain)
        z = np.exp(2j * np.pi * DELAY_REF_HZ * self.ts_s)
        eye = np.eye(3)
        hf = np.linalg.solve(eye - phi / z, k.astype(complex))
        hs = np.linalg.solve(eye - z * j_ss, (eye - j_ss @ a) @ hf)
        h_acc = complex(hs[2]) * (9.0 * (1.0 + z) - (1.0 / z + z * z)) / 16.0  # midpoint
        return phase_delay_samples(h_acc, DELAY_REF_HZ, self.ts_s)

    def reset(self) -> None:
        self._kf.reset()

    def update(self, t_ns: int, y_mm: float) -> Estimate:
        raise NotImplementedError(
            "rts is a non-causal smoother (offline replay only): call batch() on the whole "
            "recording; for streaming use a causal estimator"
        )

    def smoother_gains(self) -> tuple[list[FloatArray], FloatArray]:
        """J(0), J(1), … during the forward start-up, and the steady-state J."""
        a, _, q, _ = ca_model(self.ts_s, self.j_max_mm_s3, self.k_sigma, self.dy_mm)
        gains, posts, priors = gain_sequence(
            self.ts_s,
            self.j_max_mm_s3,
            self.k_sigma,
            self.dy_mm,
            self.p0_vel_mm_s,
            self.p0_acc_mm_s2,
        )
        ng = len(gains)
        js = [posts[k] @ a.T @ np.linalg.inv(priors[k]) for k in range(ng)]
        p_ss = posts[-1]
        j_ss = p_ss @ a.T @ np.linalg.inv(a @ p_ss @ a.T + q)
        return js, j_ss

    def batch(
        self, t_ns: NDArray[np.int64], y_mm: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        y = np.asarray(y_mm, dtype=float)
        n = len(y)
        if n == 0:
            return y.copy(), y.copy(), y.copy()
        xf = self._kf.batch_rows(y)  # forward posteriors as rows (3, N)
        y0 = float(y[0])
        xf[0] -= y0  # translation invariance: smooth relative to the first sample
        a = ca_model(self.ts_s, self.j_max_mm_s3, self.k_sigma, self.dy_mm)[0]
        js, j_ss = self.smoother_gains()
        ng = len(js)
        xs = np.empty_like(xf)
        xs[:, n - 1] = xf[:, n - 1]
        # steady part, k = n−2 … ng: xs(k) = (I − J A) xf(k) + J xs(k+1), in reversed time
        k_lo = min(ng, n - 1)
        if n - 2 >= k_lo:
            runner = ModalRunner(j_ss, np.eye(3) - j_ss @ a, np.eye(3))
            rev = slice(n - 2, k_lo - 1 if k_lo > 0 else None, -1)
            u = np.ascontiguousarray(xf[:, rev])
            xs[:, rev] = runner.run_rows(xf[:, n - 1], u)
        for k in range(k_lo - 1, -1, -1):
            j = js[k]
            xs[:, k] = xf[:, k] + j @ (xs[:, k + 1] - a @ xf[:, k])
        xs[0] += y0
        # â(k) belongs to k − ½: report the acceleration at the sample instant, by 4-point
        # (cubic) midpoint interpolation, 2-point at the edges
        s = xs[2]
        acc = s.copy()
        acc[:-1] = 0.5 * (s[:-1] + s[1:])
        acc[1:-2] = (9.0 * (s[1:-2] + s[2:-1]) - (s[:-3] + s[3:])) / 16.0
        return xs[0], xs[1], acc
