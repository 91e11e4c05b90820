"""The outputs' one wire form: a chunk's batch (what the services publish) and its payloads (what
a recording holds, one message per sample) are the same messages, sample by sample."""

from __future__ import annotations

import numpy as np

from loadcomp.processing.streams import EstimateChunk, ForceChunk
from loadcomp.proto import loadcomp_pb2 as pb

N = 9


def _values() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Floats that change the wire from one sample to the next: zero after a value (the refilled
    message must not keep the last one), −0.0, NaN; flags on, off, on."""
    f = np.array([1.5, 0.0, -0.0, np.nan, -2.25, 0.0, 3.0, 1e-300, 0.0])
    flag = np.array([True, False, True, True, False, False, True, False, True])
    ints = np.array([5, 0, 7, 0, 0, 11, 4_000_000_000, 2, 0], dtype=np.int64)
    return f, flag, ints


def test_a_force_chunk_batch_and_payloads_carry_every_sample_alike() -> None:
    f, flag, ints = _values()
    c = ForceChunk("ldd", ints, ints * 3, ints * 5, ints * 7, f, f[::-1].copy(), f * 2,
                   np.roll(f, 1), np.roll(f, 2), flag, ~flag)
    batch = pb.ForceBatch()
    c.add_to(batch)
    assert [m.SerializeToString() for m in batch.forces] == c.payloads()
    assert [m.SerializeToString() for m in c.messages()] == c.payloads()
    back = [pb.Force.FromString(b) for b in c.payloads()]
    assert [m.tared for m in back] == flag.tolist() and [m.late for m in back] == (~flag).tolist()
    assert [m.seq for m in back] == ints.tolist()
    assert all(m.estimator == "ldd" for m in back)
    got = np.array([m.fz_cal_n for m in back])
    assert np.array_equal(got, f, equal_nan=True) and np.signbit(got[2])


def test_an_estimate_chunk_batch_and_payloads_carry_every_sample_alike() -> None:
    f, flag, ints = _values()
    c = EstimateChunk("kf", ints, ints * 3, ints * 5, ints * 7, f, np.roll(f, 3), f * 4,
                      f[::-1].copy(), flag, 0.012, True)
    batch = pb.EstimateBatch()
    c.add_to(batch)
    assert [m.SerializeToString() for m in batch.estimates] == c.payloads()
    assert [m.SerializeToString() for m in c.messages()] == c.payloads()
    back = [pb.Estimate.FromString(b) for b in c.payloads()]
    assert [m.late for m in back] == flag.tolist()
    assert all(m.estimator == "kf" and m.delay_s == 0.012 and m.causal for m in back)
    assert np.array_equal(np.array([m.a_mm_s2 for m in back]), f[::-1], equal_nan=True)
