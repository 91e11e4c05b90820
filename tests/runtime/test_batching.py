"""Pose-aligned batches of the high-rate stream, and their split back into per-sample messages."""

from __future__ import annotations

from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.runtime.batching import PoseAlignedOutbox
from loadcomp.runtime.topics import batch_topic, message_class, unbatched

MS = 1_000_000


def _outbox(**kw: int) -> tuple[PoseAlignedOutbox[int], list[list[int]]]:
    sent: list[list[int]] = []
    return PoseAlignedOutbox(sent.append, lambda t: t, **kw), sent


def test_records_wait_for_the_pose_they_answer_and_go_out_with_it() -> None:
    box, sent = _outbox(max_hold_ns=50 * MS)
    box.add([1 * MS], 1 * MS)
    box.add([2 * MS], 2 * MS)
    box.on_pose(int(2.5 * MS))  # the estimator now waits for a record received at ≥ 2.5 ms
    assert sent == []
    box.add([3 * MS], 3 * MS)  # that record: out at once, with everything before it
    assert sent == [[1 * MS, 2 * MS, 3 * MS]]
    box.add([4 * MS], 4 * MS)  # no pose waiting: held
    assert sent == [[1 * MS, 2 * MS, 3 * MS]]
    assert (box.batches, box.records) == (1, 3)


def test_a_pose_seen_after_its_answer_arrived_flushes_at_once() -> None:
    box, sent = _outbox(max_hold_ns=50 * MS)
    box.add([1 * MS, 2 * MS], 2 * MS)
    box.on_pose(int(1.5 * MS))  # the pose's message came over the bus after the 2 ms record
    assert sent == [[1 * MS, 2 * MS]]
    box.on_pose(int(1.8 * MS))  # answered already by the 2 ms record: nothing to do
    box.add([3 * MS], 3 * MS)
    assert sent == [[1 * MS, 2 * MS]]


def test_two_poses_waiting_are_both_answered() -> None:
    box, sent = _outbox(max_hold_ns=50 * MS)
    box.on_pose(1 * MS)
    box.on_pose(5 * MS)
    box.add([2 * MS], 2 * MS)
    box.add([3 * MS], 3 * MS)
    box.add([6 * MS], 6 * MS)
    assert sent == [[2 * MS], [3 * MS, 6 * MS]]


def test_without_poses_nothing_waits_longer_than_the_hold_or_beyond_the_size() -> None:
    box, sent = _outbox(max_hold_ns=4 * MS, max_records=3)
    box.add([0], 0)
    box.poll(3 * MS)
    assert sent == []
    box.poll(4 * MS)
    assert sent == [[0]]
    box.add([10 * MS, 10 * MS + 1, 10 * MS + 2], 10 * MS + 2)  # the size bound
    assert sent[-1] == [10 * MS, 10 * MS + 1, 10 * MS + 2]
    box.add([20 * MS], 20 * MS)
    box.flush()
    assert sent[-1] == [20 * MS]


def test_batches_split_into_the_messages_a_recording_holds() -> None:
    w = [pb.Wrench(seq=k, recv_time_ns=k * MS, force_n=0.5 * k) for k in range(3)]
    batch = pb.WrenchBatch(wrenches=w)
    split = unbatched("cell1/ft/wrenches", pb.WrenchBatch.FromString(batch.SerializeToString()))
    assert [k for k, _ in split] == ["cell1/ft/wrench"] * 3
    assert [m.SerializeToString() for _, m in split] == [m.SerializeToString() for m in w]
    forces = pb.ForceBatch(forces=[pb.Force(estimator="ldd", seq=1), pb.Force(estimator="kf")])
    assert [k for k, _ in unbatched("cell1/forces", forces)] == ["cell1/force/ldd",
                                                                "cell1/force/kf"]
    est = pb.EstimateBatch(estimates=[pb.Estimate(estimator="diff"), pb.Estimate(estimator="kf")])
    assert [k for k, _ in unbatched("cell1/estimates", est)] == ["cell1/estimate/diff",
                                                                "cell1/estimate/kf"]
    depths = [pb.RefDepth(seq=k, displacement_mm=0.1 * k) for k in range(4)]
    split = unbatched("cell1/ref/depths", pb.RefDepthBatch(samples=depths))
    assert [k for k, _ in split] == ["cell1/ref/depth"] * 4
    assert [m.SerializeToString() for _, m in split] == [m.SerializeToString() for m in depths]
    pose = pb.Pose(seq=4)
    assert unbatched("cell1/robot/pose", pose) == [("cell1/robot/pose", pose)]
    assert message_class("cell1/forces") is pb.ForceBatch
    assert message_class("cell1/ft/wrenches") is pb.WrenchBatch
    assert message_class("cell1/estimates") is pb.EstimateBatch
    assert message_class("cell1/ref/depths") is pb.RefDepthBatch


def test_a_per_sample_topic_names_the_batch_topic_that_carries_it() -> None:
    assert batch_topic("ft/wrench") == "ft/wrenches"
    assert batch_topic("force/*") == "forces"
    assert batch_topic("force/ldd") == "forces"
    assert batch_topic("estimate/kf") == "estimates"
    assert batch_topic("ref/depth") == "ref/depths"
    assert batch_topic("robot/pose") is None
