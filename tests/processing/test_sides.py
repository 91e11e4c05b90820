"""Side inputs: an estimator that takes the force (or the accelerometer) sees every sample once,
in time order, before the pose that follows it — whatever the chunking."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import pytest

from loadcomp.processing import estimators as registry
from loadcomp.processing.estimators.base import Estimate, Estimator
from loadcomp.processing.front import ForceFront
from loadcomp.processing.node import EstimationNode, ProcessingNode
from loadcomp.processing.offline import run_windows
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
