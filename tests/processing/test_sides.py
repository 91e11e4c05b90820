"""Side inputs: an estimator that takes the force (or the accelerometer) sees every sample once,
in time order, before the pose that follows it — whatever the chunking."""

from __future__ import annotations

from dataclasses import replace
from typing import ClassVar

import numpy as np
import pytest

from loadcomp.processing import estimators as registry
from loadcomp.processing.estimators.base import Estimate, Estimator
from loadcomp.processing.front import ForceFront
from loadcomp.processing.node import EstimationNode, ProcessingNode, outputs_by_kind
from loadcomp.processing.offline import NodeInputs, run_node, run_windows
from loadcomp.processing.sides import SideFeed
from loadcomp.processing.streams import slice_rows
from tests.processing.conftest import calibrated, estimators, session


class Witness(Estimator):
    """Writes down what it is given; estimates nothing (a = 0)."""

    name: ClassVar[str] = "witness"
    side_inputs: ClassVar[tuple[str, ...]] = ("accel", "force")

    def __init__(self, ts_s: float = 0.004) -> None:
        super().__init__(ts_s)
        self.log: list[tuple[str, int, float]] = []

    @property
    def delay_samples(self) -> float:
        return 0.0

    def reset(self) -> None:
        self.log.clear()

    def observe(self, stream: str, t_ns: int, value: float) -> None:
        self.log.append((stream, t_ns, value))

    def update(self, t_ns: int, y_mm: float) -> Estimate:
        self.log.append(("pose", t_ns, y_mm))
        return y_mm, 0.0, 0.0


@pytest.fixture
def witness(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(registry.ESTIMATORS, "witness", Witness)


def _log(node: ProcessingNode) -> list[tuple[str, int, float]]:
    est = node.est.bank.estimators["witness"]
    assert isinstance(est, Witness)
    return est.log


@pytest.mark.usefixtures("witness")
def test_every_force_sample_is_observed_once_in_order_before_its_pose() -> None:
    sess = session("TA22-50mm-120cpm-8x")
    st = calibrated().with_estimators(estimators("diff", "witness"))
    logs = []
    for width in (100_000_000, 3_000_000):
        node = ProcessingNode(st)
        for _ in run_windows(node, sess.inputs.windows(width)):
            pass
        logs.append(_log(node))
    assert logs[0] == logs[1]  # the same samples, values and order however the streams are cut
    log = logs[0]
    poses = [t for s, t, _ in log if s == "pose"]
    forces = [(t, v) for s, t, v in log if s == "force"]
    accels = [t for s, t, _ in log if s == "accel"]  # the simulated cell's accelerometer
    assert accels == sorted(accels) and len(set(accels)) == len(accels) > 100
    log = [x for x in log if x[0] != "accel"]
    # exactly the calibrated forces of the front with τ_first < t ≤ τ_last, each once
    t, f, _ = ForceFront(st)(sess.inputs.wrench)
    inside = (t > poses[0]) & (t <= poses[-1])
    assert [x for x, _ in forces] == t[inside].tolist()
    np.testing.assert_array_equal([v for _, v in forces], f[inside])
    # each one given before the first pose at or after it, after the one before
    last_pose = -(1 << 62)
    for s, ti, _ in log:
        if s == "pose":
            last_pose = ti
        else:
            assert ti > last_pose
    nxt = np.searchsorted(poses, [x for x, _ in forces], side="left")
    pos_in_log = {(s, ti): i for i, (s, ti, _) in enumerate(log)}
    for (ti, _), k in zip(forces, nxt, strict=True):
        assert pos_in_log[("force", ti)] < pos_in_log[("pose", poses[k])]


@pytest.mark.usefixtures("witness")
def test_a_pose_waits_for_the_accelerometer_at_its_time() -> None:
    sess = session("TA22-50mm-120cpm-8x")
    st = calibrated().with_estimators(estimators("witness"))
    node = EstimationNode(st, live=False)
    p = sess.inputs.pose
    node.on_wrenches(sess.inputs.wrench)  # every force there: only the accelerometer is awaited
    assert node.on_poses(slice_rows(p, 0, 50)) == []  # no accelerometer sample yet: all wait
    t0 = int(node._p.col("tau")[0])
    t_acc = t0 + np.arange(0, 100_000_000, 10_000_000, dtype=np.int64)  # 100 Hz for 0.1 s
    out = node.on_side("accel", t_acc, t_acc + 5_000_000, np.full(len(t_acc), 9806.65))
    log = node.bank.estimators["witness"].log  # type: ignore[attr-defined]
    poses = [t for s, t, _ in log if s == "pose"]
    assert 0 < len(poses) == len(out[0]) < 50  # the poses up to the last sample went out
    assert poses[-1] <= t_acc[-1] < int(node._p.col("tau")[0])  # …and no further
    assert [t for s, t, _ in log if s == "accel"] == [x for x in t_acc.tolist()
                                                      if poses[0] < x <= poses[-1]]


def test_unknown_side_input_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    class Odd(Witness):
        name: ClassVar[str] = "odd"
        side_inputs: ClassVar[tuple[str, ...]] = ("temperature",)

    monkeypatch.setitem(registry.ESTIMATORS, "odd", Odd)
    with pytest.raises(ValueError, match="unknown side input"):
        SideFeed(calibrated().with_estimators(estimators("odd")).bank(live=True))


def _accel_gap(inp: NodeInputs, lo_ns: int, hi_ns: int) -> NodeInputs:
    """The inputs with the accelerometer readings received in [lo, hi) gone."""
    a = inp.accel
    assert a is not None
    keep = np.flatnonzero((a.recv_time_ns < lo_ns) | (a.recv_time_ns >= hi_ns))
    return replace(inp, accel=type(a)(a.seq[keep], a.timestamp_ms[keep], a.recv_time_ns[keep],
                                      a.g_xyz[keep]))


def test_an_accelerometer_that_stops_holds_back_only_its_own_estimator() -> None:
    """It stops for 3 s mid-run and comes back: after a bound of silence it is out — accel_kf's
    estimates flagged late and no pose waits for it; back, nothing is flagged. kf_ss, which
    does not take it, never waits for it: its forces are never late, and the same bytes however
    the streams are cut. Until the stream is out (the outage's first 2B) accel_kf's poses wait
    for it as for any late stream, so its forces there are decided by the compensator's own
    stall rule: flagged late, and the only samples where the cut of the streams shows."""
    inp = session("TA22-50mm-120cpm-8x").inputs
    st = calibrated().with_estimators(estimators("kf_ss", "accel_kf"))
    b = st.bound_ns
    r0 = int(inp.pose.recv_time_ns[0])
    lo, hi = r0 + 1_500_000_000, r0 + 4_500_000_000
    gap = _accel_gap(inp, lo, hi)
    cuts = []
    for width in (100_000_000, 3_000_000):
        _, forces, _ = outputs_by_kind(o for chunk in run_windows(ProcessingNode(st),
                                                                  gap.windows(width))
                                       for o in chunk)
        cuts.append({n: (np.concatenate([c.recv_time_ns for c in forces if c.estimator == n]),
                         np.concatenate([c.fz_comp_n for c in forces if c.estimator == n]),
                         np.concatenate([c.late for c in forces if c.estimator == n]))
                     for n in ("kf_ss", "accel_kf")})
    (r, f1, l1), (r2, f2, l2) = cuts[0]["kf_ss"], cuts[1]["kf_ss"]
    assert (r == r2).all() and (f1 == f2).all() and not (l1 | l2).any()
    (r, f1, l1), (r2, f2, l2) = cuts[0]["accel_kf"], cuts[1]["accel_kf"]
    assert (r == r2).all()
    differ = (f1 != f2) | (l1 != l2)
    assert (l1 | l2)[differ].all()
    # (a force sample takes the estimate for its time + the estimator's delay: from before the
    # outage on)
    assert not differ[(r <= lo - b) | (r > lo + 2 * b + 50_000_000)].any()
    res = run_node(gap, st)
    e, ref = res.estimates["accel_kf"], res.estimates["kf_ss"]
    r = e.recv_time_ns
    assert not ref.late.any()
    assert gap.accel is not None
    ra = gap.accel.recv_time_ns  # out: nothing received in (r − 2B, r − B]
    out = (np.searchsorted(ra, r - b, side="right")
           == np.searchsorted(ra, r - 2 * b, side="right")) & (r - 2 * b > r0)
    assert out[(r > lo + 2 * b) & (r <= hi + b)].all() and not out[r < lo + b].any()
    assert e.late[out].all()
    assert e.late[(r > lo + 20_000_000) & (r <= hi)].all()  # (the onset: by the stall rule)
    assert not e.late[(r > hi + b + 10_000_000) | (r < lo - 50_000_000)].any()
    assert res.counters.side_out == int(out.sum())


@pytest.mark.usefixtures("witness")
def test_an_accelerometer_that_never_comes_costs_the_others_nothing() -> None:
    """No accelerometer at all: the EGM-only estimator's poses go out as soon as their force
    is here; after the first 2B of poses (which wait for it, as a stream that starts with the
    poses must not be out at its start) the fusion's too, flagged late; the service logs it."""
    sess = session("TA22-50mm-120cpm-8x")
    st = calibrated().with_estimators(estimators("diff", "witness"))
    node = EstimationNode(st, live=False)
    p = sess.inputs.pose
    node.on_wrenches(sess.inputs.wrench)
    first = node.on_poses(slice_rows(p, 0, 40))  # 160 ms < 2B: the fusion waits for it
    assert [(c.estimator, len(c), c.late.any()) for c in first] == [("diff", 40, False)]
    then = node.on_poses(slice_rows(p, 40, 200))  # now out: everything goes, the fusion flagged
    by = {c.estimator: c for c in then}
    assert len(by["diff"]) == 160 and len(by["witness"]) == 200
    assert not by["diff"].late.any() and by["witness"].late.all()
    ev = node.sides.new_events()
    assert len(ev) == 1 and "accel out" in ev[0] and "witness" in ev[0] and "diff" not in ev[0]
    r = p.recv_time_ns[:200]
    assert node.counters.side_out == int((r - 2 * st.bound_ns > r[0]).sum()) > 90
    bare = NodeInputs(sess.inputs.pose, sess.inputs.wrench, sess.inputs.states,
                      sess.inputs.reference, sess.inputs.boxes)
    res = run_node(bare, st)
    assert not res.estimates["diff"].late.any() and res.estimates["witness"].late.all()


def test_a_side_stream_is_out_after_a_bound_of_silence_and_keeps_a_bounded_history() -> None:
    from loadcomp.processing.sides import MAX_HISTORY, SideStream

    b = 200
    s = SideStream()
    first = 0
    poses = np.array([100, 400, 401, 700, 899, 900, 1300], dtype=np.int64)
    assert s.out(poses, b, first).tolist() == [False, False, True, True, True, True, True]
    s.add(np.array([500]), np.array([500]), np.array([1.0]))  # received at 500
    # out: nothing in (r − 400, r − 200]; never in the first 2B of poses
    assert s.out(poses, b, first).tolist() == [False, False, True, False, False, True, True]
    n = MAX_HISTORY + 5000
    t = np.arange(n, dtype=np.int64)
    s.add(t + 600, t + 600, np.zeros(n))
    assert len(s.buf) == len(s.recv) == MAX_HISTORY
    assert s.out(np.array([n + 700, n + 1200], dtype=np.int64), b, first).tolist() == [
        False, True]
