"""The node's inputs and outputs as chunks of columns, and their wire form.

A chunk holds consecutive samples of one stream (one sample live, thousands in replay); the node
gives the same numbers however a stream is cut. Inputs are built from the ingest's messages
(:meth:`PoseChunk.from_messages`, :meth:`WrenchChunk.from_messages`) or from recorded columns;
outputs become messages in exactly one place (``EstimateChunk._each``, ``ForceChunk._each``: the
batch a service publishes and the payloads a recording holds), so the live services and replay
write the same bytes.
Units: times ns, z mm (up positive), forces N (compression positive), accelerations mm/s² (up).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, fields
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from loadcomp.processing.peak_stage import GAP, POSE_GAP, SATURATED
from loadcomp.proto import loadcomp_pb2 as pb

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


C = TypeVar("C")


def concat(cls: type[C], chunks: Sequence[C], **scalars: Any) -> C:
    """One chunk of ``cls`` from several in order; ``scalars``: the non-array fields (taken
    from the first chunk when there is one)."""
    names = [f.name for f in fields(cls)]  # type: ignore[arg-type]
    kw: dict[str, Any] = {}
    for n in names:
        if n in scalars:
            kw[n] = getattr(chunks[0], n) if chunks else scalars[n]
        elif chunks:
            kw[n] = np.concatenate([getattr(c, n) for c in chunks])
        else:
            kw[n] = np.zeros(0, dtype=bool if n in ("late", "tared") else
                             (np.float64 if n.endswith(("_mm", "_n", "_s2", "_kg", "_s"))
                              else np.int64))
    return cls(**kw)


def _f(values: Sequence[float]) -> FloatArray:
    return np.fromiter(values, dtype=np.float64, count=len(values))


@dataclass(frozen=True, slots=True)
class PoseChunk:
    """EGM poses: ``flags`` carries :data:`~loadcomp.processing.peak_stage.POSE_GAP`."""

    seq: IntArray
    source_time_ns: IntArray
    recv_time_ns: IntArray
    z_mm: FloatArray
    flags: IntArray

    def __len__(self) -> int:
        return len(self.seq)

    @staticmethod
    def flags_of(gap_before: IntArray, stale_before: BoolArray, restart_before: BoolArray
                 ) -> IntArray:
        return np.where((gap_before != 0) | stale_before | restart_before, POSE_GAP,
                        0).astype(np.int64)

    @classmethod
    def from_messages(cls, msgs: Sequence[pb.Pose]) -> PoseChunk:
        ints = np.array([(m.seq, m.source_time_ns, m.recv_time_ns,
                          POSE_GAP if (m.gap_before or m.stale_before or m.restart_before) else 0)
                         for m in msgs], dtype=np.int64).reshape(len(msgs), 4).T
        return cls(ints[0], ints[1], ints[2], _f([m.z_mm for m in msgs]), ints[3])


@dataclass(frozen=True, slots=True)
class WrenchChunk:
    """Net F/T records on the compression axis: ``gap_before`` records missing before each;
    ``flags`` carries :data:`~loadcomp.processing.peak_stage.GAP` and ``SATURATED``."""

    seq: IntArray
    source_time_ns: IntArray
    recv_time_ns: IntArray
    ft_sequence: IntArray
    force_n: FloatArray
    gap_before: IntArray
    flags: IntArray

    def __len__(self) -> int:
        return len(self.seq)

    @staticmethod
    def flags_of(gap_before: IntArray, stale_before: BoolArray, saturated: BoolArray,
                 error: BoolArray) -> IntArray:
        return (np.where((gap_before != 0) | stale_before, GAP, 0)
                | np.where(saturated | error, SATURATED, 0)).astype(np.int64)

    @classmethod
    def from_messages(cls, msgs: Sequence[pb.Wrench]) -> WrenchChunk:
        ints = np.array([(m.seq, m.source_time_ns, m.recv_time_ns, m.ft_sequence, m.gap_before,
                          (GAP if (m.gap_before or m.stale_before) else 0)
                          | (SATURATED if (m.saturated or m.error) else 0))
                         for m in msgs], dtype=np.int64).reshape(len(msgs), 6).T
        return cls(ints[0], ints[1], ints[2], ints[3], _f([m.force_n for m in msgs]), ints[4],
                   ints[5])


@dataclass(frozen=True, slots=True)
class EstimateChunk:
    """One estimator's estimates for successive poses (``time_ns``: the pose on the common
    timeline; the estimate describes ``time_ns − delay_s``)."""

    estimator: str
    seq: IntArray
    source_time_ns: IntArray
    recv_time_ns: IntArray
    time_ns: IntArray
    z_corr_mm: FloatArray
    p_mm: FloatArray
    v_mm_s: FloatArray
    a_mm_s2: FloatArray
    late: BoolArray
    delay_s: float
    causal: bool

    def __len__(self) -> int:
        return len(self.seq)

    def _each(self, new: Callable[[], pb.Estimate]) -> Iterator[pb.Estimate]:
        """Every sample as an Estimate message from ``new`` (:meth:`_shared` set), filled: the
        one wire form of estimates."""
        for q, s, r, t, z, p, v, a, lt in zip(
                self.seq.tolist(), self.source_time_ns.tolist(), self.recv_time_ns.tolist(),
                self.time_ns.tolist(), self.z_corr_mm.tolist(), self.p_mm.tolist(),
                self.v_mm_s.tolist(), self.a_mm_s2.tolist(), self.late.tolist(), strict=True):
            m = new()
            m.seq, m.source_time_ns, m.recv_time_ns, m.time_ns = q, s, r, t
            m.z_corr_mm, m.p_mm, m.v_mm_s, m.a_mm_s2, m.late = z, p, v, a, lt
            yield m

    def _shared(self) -> dict[str, Any]:
        """The fields every sample's message has alike."""
        return {"estimator": self.estimator, "delay_s": self.delay_s, "causal": self.causal}

    def add_to(self, batch: pb.EstimateBatch) -> None:
        """Append every sample to ``batch``."""
        add, shared = batch.estimates.add, self._shared()
        for _ in self._each(lambda: add(**shared)):
            pass  # (each sample is filled in its new element of the batch)

    def messages(self) -> list[pb.Estimate]:
        batch = pb.EstimateBatch()
        self.add_to(batch)
        return list(batch.estimates)

    def payloads(self) -> list[bytes]:
        """The serialized Estimate message of every sample (one message, refilled)."""
        one = pb.Estimate(**self._shared())
        return [m.SerializeToString() for m in self._each(lambda: one)]

    @classmethod
    def from_messages(cls, msgs: Sequence[pb.Estimate]) -> EstimateChunk:
        m0 = msgs[0]
        n = len(msgs)
        ints = np.array([(m.seq, m.source_time_ns, m.recv_time_ns, m.time_ns or m.recv_time_ns,
                          m.late) for m in msgs], dtype=np.int64).reshape(n, 5).T
        flts = np.array([(m.z_corr_mm, m.p_mm, m.v_mm_s, m.a_mm_s2) for m in msgs],
                        dtype=np.float64).reshape(n, 4).T
        return cls(m0.estimator, ints[0], ints[1], ints[2], ints[3], flts[0], flts[1], flts[2],
                   flts[3], ints[4] != 0, m0.delay_s, m0.causal)


@dataclass(frozen=True, slots=True)
class ForceChunk:
    """One estimator's compensated forces for successive wrenches."""

    estimator: str
    seq: IntArray
    source_time_ns: IntArray
    recv_time_ns: IntArray
    time_ns: IntArray
    fz_cal_n: FloatArray
    fz_mes_n: FloatArray
    fz_comp_n: FloatArray
    a_mm_s2: FloatArray
    m_tool_kg: FloatArray
    tared: BoolArray
    late: BoolArray

    def __len__(self) -> int:
        return len(self.seq)

    def _each(self, new: Callable[[], pb.Force]) -> Iterator[pb.Force]:
        """Every sample as a Force message from ``new`` (with this chunk's estimator), filled:
        the one wire form of forces."""
        for q, s, r, t, fcal, fm, fc, a, mk, td, lt in zip(
                self.seq.tolist(), self.source_time_ns.tolist(), self.recv_time_ns.tolist(),
                self.time_ns.tolist(), self.fz_cal_n.tolist(), self.fz_mes_n.tolist(),
                self.fz_comp_n.tolist(), self.a_mm_s2.tolist(), self.m_tool_kg.tolist(),
                self.tared.tolist(), self.late.tolist(), strict=True):
            m = new()
            m.seq, m.source_time_ns, m.recv_time_ns, m.time_ns = q, s, r, t
            m.fz_cal_n, m.fz_mes_n, m.fz_comp_n, m.a_mm_s2 = fcal, fm, fc, a
            m.m_tool_kg, m.tared, m.late = mk, td, lt
            yield m

    def add_to(self, batch: pb.ForceBatch) -> None:
        """Append every sample to ``batch``."""
        add, e = batch.forces.add, self.estimator
        for _ in self._each(lambda: add(estimator=e)):
            pass  # (each sample is filled in its new element of the batch)

    def payloads(self) -> list[bytes]:
        """The serialized Force message of every sample (one message, refilled)."""
        one = pb.Force(estimator=self.estimator)
        return [m.SerializeToString() for m in self._each(lambda: one)]

    def messages(self) -> list[pb.Force]:
        batch = pb.ForceBatch()
        self.add_to(batch)
        return list(batch.forces)


class WrenchBuffer:
    """Wrench messages held until the node needs them: a live service hands the node one chunk
    of the wrenches received since the last time it needed them, instead of one call per record.
    The outputs do not change (they depend on timestamps only); the calls, and their fixed cost,
    shrink by the records per chunk."""

    def __init__(self, limit: int = 64) -> None:
        self.limit = limit
        self._msgs: list[pb.Wrench] = []

    def __len__(self) -> int:
        return len(self._msgs)

    def add(self, m: pb.Wrench) -> bool:
        """Hold ``m``; True when the buffer is full (take it now)."""
        self._msgs.append(m)
        return len(self._msgs) >= self.limit

    def extend(self, ms: Iterable[pb.Wrench]) -> bool:
        """Hold the wrenches of a batch; True when the buffer is full (take it now)."""
        self._msgs.extend(ms)
        return len(self._msgs) >= self.limit

    def take(self) -> WrenchChunk | None:
        """Everything held, as one chunk (None when empty)."""
        if not self._msgs:
            return None
        msgs, self._msgs = self._msgs, []
        return WrenchChunk.from_messages(msgs)


def slice_rows(chunk: C, a: int, b: int) -> C:
    """Rows [a, b) of an input chunk."""
    return type(chunk)(*(getattr(chunk, f.name)[a:b] for f in fields(chunk)))  # type: ignore


Output = EstimateChunk | ForceChunk | pb.Peak
"""What the node's stages publish."""


__all__ = ["EstimateChunk", "ForceChunk", "Output", "PoseChunk", "WrenchBuffer", "WrenchChunk",
           "concat", "slice_rows"]
