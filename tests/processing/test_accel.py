"""The tool accelerometer as a side input: its readings on the timeline (projection, units,
clock) and the fusion estimator ``accel_kf`` (EGM + accelerometer)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from loadcomp.analysis.campaign import _rows_for
from loadcomp.processing.accel import G_STANDARD_MM_S2, AccelChunk, AccelFront, accel_spec
from loadcomp.processing.estimators import EGM_FT, EGM_FT_ACCEL, make_estimator
from loadcomp.processing.estimators.accel_kf import AccelKalman
from loadcomp.processing.offline import NodeInputs, run_node
from tests.processing.conftest import calibrated, estimators, session


def _chunk(ts_ms: np.ndarray, recv: np.ndarray, g: np.ndarray) -> AccelChunk:
    return AccelChunk(np.arange(len(ts_ms), dtype=np.int64), ts_ms, recv, g)


def test_front_projects_on_the_axis_in_mm_s2_and_maps_the_device_clock() -> None:
    n = 300
    ts = np.arange(n) * 10.0  # ms, the MOT1100's 10 ms interval
    epoch = 1_000_000_000_000
    lat = 3_000_000 + (np.arange(n) % 7) * 400_000  # ns: a floor plus jitter
    recv = epoch + (ts * 1e6).astype(np.int64) + lat
    tilt = math.radians(2.0)
    g = np.column_stack((np.full(n, math.sin(tilt)), np.zeros(n), np.full(n, math.cos(tilt))))
    front = AccelFront(accel_spec(), axis=(math.sin(tilt), 0.0, math.cos(tilt)))
    t, r, v = front(_chunk(ts, recv, g))
    assert np.allclose(v, G_STANDARD_MM_S2)  # the tilt taken out: exactly 1 g
    z_only = AccelFront(accel_spec())(_chunk(ts, recv, g))[2]
    assert np.allclose(z_only, G_STANDARD_MM_S2 * math.cos(tilt))
    assert np.all(np.diff(t) > 0) and np.array_equal(r, recv)
    # after the first block the jitter is gone: t = device time + the minimum latency
    late = ts > 1500
    assert np.abs(t[late] - (epoch + (ts[late] * 1e6).astype(np.int64) + 3_000_000)).max() < 2000


def test_front_gives_the_same_bits_one_reading_at_a_time_as_all_at_once() -> None:
    """Live hands the front one reading per call, replay thousands: a tilted axis (every
    component non-zero) must project each reading to the same bits either way."""
    rng = np.random.default_rng(3)
    n = 500
    ts = np.arange(n) * 10.0
    recv = 1_000_000_000_000 + (ts * 1e6).astype(np.int64) + 3_000_000
    g = rng.normal([0.017, 0.0002, 1.0], 0.05, size=(n, 3))
    axis = (0.0173895, 0.0001467, 0.9998488)
    whole = AccelFront(accel_spec(), axis)(_chunk(ts, recv, g))[2]
    one = AccelFront(accel_spec(), axis)
    single = np.concatenate([one(_chunk(ts[i:i + 1], recv[i:i + 1], g[i:i + 1]))[2]
                             for i in range(n)])
    assert whole.tobytes() == single.tobytes()


def test_front_refuses_a_zero_axis() -> None:
    with pytest.raises(ValueError, match="non-zero"):
        AccelFront(accel_spec(), axis=(0.0, 0.0, 0.0))


def test_accel_kf_is_the_textbook_kalman_filter() -> None:
    """The filter written out on floats against filterpy's matrix Kalman filter (Joseph form):
    the class docstring's F(Δt), Q(Δt), the two measurements, over irregular events."""
    from filterpy.kalman import KalmanFilter

    est = make_estimator("accel_kf", 0.004)
    assert isinstance(est, AccelKalman)
    ref = KalmanFilter(dim_x=4, dim_z=1)
    rng = np.random.default_rng(11)
    qj, qb = est.jerk_mm_s3 ** 2, est.bias_walk_mm_s2 ** 2
    t, t_last = 1_000_000_000, 0
    for i in range(600):
        t += int(rng.integers(200_000, 6_000_000))  # poses and readings out of step
        reading = i % 3 == 2
        value = float(rng.normal(G_STANDARD_MM_S2 + 2000.0 * math.sin(t * 1e-9), 50.0))
        y = float(20.0 * math.sin(t * 1e-9) + rng.normal(0.0, 0.01))
        if i == 0:
            est.update(t, y)
            ref.x = np.array([[y], [0.0], [0.0], [0.0]])
            ref.P = np.diag([est.sigma_pos_mm ** 2, 100.0 ** 2, 1000.0 ** 2,
                             est.p0_bias_mm_s2 ** 2])
            t_last = t
            continue
        dt = (t - t_last) * 1e-9
        t_last = t
        ref.F = np.array([[1, dt, dt * dt / 2, 0], [0, 1, dt, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
        q = np.zeros((4, 4))
        q[:3, :3] = qj * np.array([[dt ** 5 / 20, dt ** 4 / 8, dt ** 3 / 6],
                                   [dt ** 4 / 8, dt ** 3 / 3, dt ** 2 / 2],
                                   [dt ** 3 / 6, dt ** 2 / 2, dt]])
        q[3, 3] = qb * dt
        ref.Q = q
        ref.predict()
        if reading:
            est.observe("accel", t, value)
            ref.update(np.array([[value - G_STANDARD_MM_S2]]), R=est.sigma_acc_mm_s2 ** 2,
                       H=np.array([[0.0, 0.0, 1.0, 1.0]]))
        else:
            got = est.update(t, y)
            ref.update(np.array([[y]]), R=est.sigma_pos_mm ** 2,
                       H=np.array([[1.0, 0.0, 0.0, 0.0]]))
            np.testing.assert_allclose(got, ref.x[:3, 0], rtol=1e-9, atol=1e-9)


def test_accel_kf_follows_what_the_egm_cannot_see_and_learns_the_bias() -> None:
    """Motion at 2 Hz plus a 60 Hz ringing on the tool only: EGM sees the 2 Hz part (at 250
    Hz), the accelerometer both (at 1 kHz, +150 mm/s² bias); the fused estimate tracks the
    ringing the EGM-only filter misses."""
    ts = 0.004
    t_pose = np.arange(0, 6.0, ts)
    w, wr = 2 * math.pi * 2.0, 2 * math.pi * 60.0
    a_slow = lambda t: -40.0 * w * w * np.sin(w * t)  # noqa: E731
    a_ring = lambda t: 2000.0 * np.sin(wr * t)  # noqa: E731
    fused = make_estimator("accel_kf", ts, jerk_mm_s3=3e6)
    egm_only = make_estimator("kf_ss", ts)
    t_acc = np.arange(0, 6.0, 0.001)
    f_acc = G_STANDARD_MM_S2 + a_slow(t_acc) + a_ring(t_acc) + 150.0
    j = 0
    est_f, est_e = [], []
    for tp in t_pose:
        tn = round(tp * 1e9)
        while j < len(t_acc) and round(t_acc[j] * 1e9) <= tn:
            if tp > 0:
                fused.observe("accel", round(t_acc[j] * 1e9), float(f_acc[j]))
            j += 1
        y = 40.0 * math.sin(w * tp)
        est_f.append(fused.update(tn, y)[2])
        est_e.append(egm_only.update(tn, y)[2])
    true = a_slow(t_pose) + a_ring(t_pose)
    last = t_pose > 3.0
    err_f = np.sqrt(np.mean((np.array(est_f)[last] - true[last]) ** 2))
    err_e = np.sqrt(np.mean((np.array(est_e)[last] - true[last]) ** 2))
    assert err_f < 0.25 * err_e, (err_f, err_e)
    assert err_f < 500.0
    with pytest.raises(NotImplementedError):
        fused.observe("force", 0, 1.0)


def _steady(name: str, interval_ms: int, jitter_ms: float = 0.0, **params: float
            ) -> tuple[float, float, float, float]:
    """Estimator ``name`` on a steady 2.5 Hz sinusoid (10 mm) read every ``interval_ms`` (each
    reading's time moved by up to ±``jitter_ms``): â's lag (samples) and gain from the fitted
    sinusoid, the residual's rms (mm/s²) and the estimator's delay_samples."""
    f, ts, n = 2.5, 0.004, 6000
    w = 2 * math.pi * f
    est = make_estimator(name, ts, **params)
    t = np.arange(n) * ts
    t_acc = np.arange(0, n * ts, interval_ms / 1000)
    t_acc = t_acc + np.random.default_rng(3).uniform(-jitter_ms, jitter_ms, len(t_acc)) / 1000
    j, a = 0, []
    for k in range(n):
        tn = round(t[k] * 1e9)
        while j < len(t_acc) and round(t_acc[j] * 1e9) <= tn:
            if k > 0:
                est.observe("accel", round(t_acc[j] * 1e9),
                            G_STANDARD_MM_S2 - 10 * w * w * math.cos(w * t_acc[j]))
            j += 1
        a.append(est.update(tn, 10 * math.cos(w * t[k]))[2])
    sl = slice(2000, 5000)
    basis = np.column_stack([np.cos(w * t[sl]), np.sin(w * t[sl])])
    (c, s), *_ = np.linalg.lstsq(basis, np.array(a)[sl], rcond=None)
    rms = float(np.sqrt(np.mean((np.array(a)[sl] - basis @ np.array([c, s])) ** 2)))
    phase = (math.atan2(s, c) - math.pi + math.pi) % (2 * math.pi) - math.pi
    return phase / (w * ts), math.hypot(c, s) / (10 * w * w), rms, est.delay_samples


@pytest.mark.parametrize(("interval_ms", "lag_ms"), [(10, 4.0), (1, 0.0)])
def test_accel_kf_lags_by_the_readings_mean_age(interval_ms: int, lag_ms: float) -> None:
    """A steady 2.5 Hz sinusoid, exact readings every ``interval_ms``: â lags the true a by the
    newest reading's mean age at the poses (its default ``lag_ms`` is the MOT1100's case)."""
    lag, gain, _, delay = _steady("accel_kf", interval_ms, lag_ms=lag_ms)
    assert lag == pytest.approx(delay, abs=0.02)
    assert gain == pytest.approx(1.0, abs=0.002)
    if interval_ms == 10:
        assert make_estimator("accel_kf", 0.004).delay_samples == delay


def test_accel_kfl_lags_by_its_hold_at_every_pose_where_accel_kf_swings_with_the_reading_age(
        ) -> None:
    """Readings every 10 ms (the MOT1100), poses every 4 ms: accel_kf's â is a staircase (its
    lag swings with the newest reading's age), accel_kfl's lags by hold_ms at every pose — the
    same sinusoid's residual is a small fraction of accel_kf's, its lag the declared one, also
    with the readings' times jittered; with a hold too short for the cubic (one reading after
    τ − hold) it interpolates linearly, with a larger residual."""
    lag_kf, _, rms_kf, _ = _steady("accel_kf", 10, lag_ms=4.0)
    for jitter in (0.0, 1.5):
        lag, gain, rms, delay = _steady("accel_kfl", 10, jitter)
        assert lag == pytest.approx(delay, abs=0.02)
        assert delay == pytest.approx(22.0e-3 / 0.004)  # hold_ms 22, lag_ms 0
        assert gain == pytest.approx(1.0, abs=0.001)
        assert rms < 0.05 * rms_kf, (rms, rms_kf)
    linear = _steady("accel_kfl", 10, hold_ms=12.0)  # one reading after τ − hold: linear only
    assert linear[1] == pytest.approx(1.0, abs=0.003) and linear[2] > 2 * rms
    lag, _, _, delay = _steady("accel_kfl", 1, hold_ms=3.0)  # a 1 kHz sensor
    assert lag == pytest.approx(delay, abs=0.02) and delay == pytest.approx(3.0e-3 / 0.004)
    assert make_estimator("accel_kfl", 0.004, hold_ms=2.0, lag_ms=0.5).delay_samples == 0.625
    with pytest.raises(ValueError, match="hold_ms"):
        make_estimator("accel_kfl", 0.004, hold_ms=0.0)


def test_accel_kfl_gives_the_filters_posterior_once_the_readings_stop() -> None:
    """No extrapolation past one reading interval: after the last reading it is accel_kf's own
    estimate (bounded), not a line drawn on from the last two readings."""
    ts, w = 0.004, 2 * math.pi * 2.0
    held, plain = make_estimator("accel_kfl", ts), make_estimator("accel_kf", ts, lag_ms=0.0)
    out_h, out_p = [], []
    for k in range(1000):  # 4 s: readings every 10 ms for the first 2 s
        tn = round(k * ts * 1e9)
        if 0 < k < 500 and k % 5 == 0:
            for est in (held, plain):
                est.observe("accel", tn - 2_000_000, G_STANDARD_MM_S2 - 40 * w * w * math.sin(
                    w * (tn - 2_000_000) * 1e-9))
        y = 40 * math.sin(w * k * ts)
        out_h.append(held.update(tn, y))
        out_p.append(plain.update(tn, y))
    assert out_h[400] != out_p[400]  # held behind the pose while the readings come
    assert out_h[510:] == out_p[510:]  # past the last reading and one interval: the filter's


def test_the_simulated_cell_feeds_the_accelerometer_to_the_fusion() -> None:
    """Free air: F_mes = −m·a_tool, so the fused estimate must explain the measured force far
    better than the EGM-only one (the arm's bending and ringing are on the tool only); the
    campaign's rows say which sensors each estimator used."""
    sess = session("free-50mm-120cpm-12x")
    assert sess.inputs.accel is not None and len(sess.inputs.accel) > 500
    st = calibrated().with_estimators(estimators("kf_ss", "accel_kf"))
    res = run_node(sess.inputs, st)
    tt = sess.truth_t_ns.astype(float)
    errs = {}
    for name in ("kf_ss", "accel_kf"):
        e = res.estimates[name]
        half = slice(len(e) // 3, None)
        a_true = np.interp(e.time_ns[half].astype(float), tt, sess.truth.a_true_mm_s2)
        lag = min(np.sqrt(np.mean((e.a_mm_s2[half] - np.interp(
            e.time_ns[half].astype(float) - d, tt, sess.truth.a_true_mm_s2)) ** 2))
            for d in np.arange(0, 30e6, 2e6))
        errs[name] = lag
        assert np.isfinite(a_true).all()
    assert errs["accel_kf"] < 0.5 * errs["kf_ss"], errs
    rows = _rows_for("free", res, None, None, 0.4)
    by = {r["estimator"]: r["sensors"] for r in rows}
    assert by == {"none": EGM_FT, "kf_ss": EGM_FT, "accel_kf": EGM_FT_ACCEL}
    # without the accelerometer's stream the fusion's estimates are flagged late, the others'
    # not (:mod:`loadcomp.processing.sides`: the stream is out)
    bare = NodeInputs(sess.inputs.pose, sess.inputs.wrench, sess.inputs.states,
                      sess.inputs.reference, sess.inputs.boxes)
    res2 = run_node(bare, st)
    assert res2.estimates["accel_kf"].late.all() and not res.estimates["accel_kf"].late.any()
    assert not res2.estimates["kf_ss"].late.any()


def test_live_estimator_subscribes_the_accelerometer_only_for_an_estimator_that_takes_it() -> None:
    """Message by message in log order (as the service gets them), the live estimator gives the
    offline node's accel_kf estimates bit for bit."""
    from loadcomp.processing.live import LiveEstimator
    from loadcomp.runtime.topics import REF_ACCEL, relative

    assert REF_ACCEL not in LiveEstimator(calibrated().with_estimators(estimators("kf"))).topics
    sess = session("free-50mm-120cpm-12x")
    st = calibrated().with_estimators(estimators("kf_ss", "accel_kf"))
    live = LiveEstimator(st)
    assert REF_ACCEL in live.topics
    got: list[float] = []
    for r in sess.raw:
        rel = relative(r.topic)
        if rel in live.topics:
            got += [a for c in live.on_message(rel, r.data) if c.estimator == "accel_kf"
                    for a in c.a_mm_s2.tolist()]
    want = run_node(sess.inputs, st).estimates["accel_kf"].a_mm_s2
    assert len(got) > 0.95 * len(want)
    np.testing.assert_array_equal(np.array(got), want[:len(got)])
