"""When the records an ingest holds go out on the bus: pose-aligned batches of a high-rate stream.

One Zenoh sample costs each publisher and each subscriber tens of µs of CPU in Python and Zenoh
whatever it carries, so at 1–7 kHz the per-record cost dominates the live path. ``netft_ingest``
therefore holds its records and publishes them together (``ft/wrenches``, one ``WrenchBatch``),
flushing when a consumer needs them, so batching costs no latency:

- the estimator waits, for each pose, for the first wrench *received at or after* that pose (the
  force at the pose's time, for the compliance correction); that record goes out the moment it
  arrives, or the moment the pose is seen if it is already held;
- the compensator needs the wrenches up to an estimate's time: they went out with that record;
- without poses (the robot idle, EGM down) nothing holds a record longer than ``max_hold_ns``
  (checked on every record and on every receive timeout), nor more than ``max_records``.

Times are host wall-clock ns (``recv_time_ns`` of poses and records are stamped by the same host);
nothing here touches the data. The recorder and the Foxglove bridge split a batch back into one
``ft/wrench`` message per record (:func:`loadcomp.runtime.topics.unbatched`), so recordings and
replay do not see batching.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Generic, TypeVar

T = TypeVar("T")

MAX_HOLD_NS = 4_000_000  # one EGM cycle: with no pose to answer, a record waits at most this long
MAX_RECORDS = 64  # ≈ 9 ms at 7 kHz: bounds a batch's size


class PoseAlignedOutbox(Generic[T]):
    """Holds records and hands them to ``send`` (in order, as one list) when a flush is due.

    ``add`` and ``poll`` run in the ingest's loop, ``on_pose`` in a Zenoh callback thread; ``lock``
    serialises them, and ``send`` runs under it (records never overtake each other). Take it to
    read ``held`` and what ``send`` counted as one consistent pair.
    """

    def __init__(self, send: Callable[[list[T]], None], recv_ns: Callable[[T], int], *,
                 max_hold_ns: int = MAX_HOLD_NS, max_records: int = MAX_RECORDS) -> None:
        self._send = send
        self._recv_ns = recv_ns
        self.max_hold_ns = max_hold_ns
        self.max_records = max_records
        self._held: list[T] = []
        self._poses: list[int] = []  # receipts (ns) of the poses no record has answered yet
        self._answered_ns = -1  # receipt of the newest record sent: poses up to it are answered
        self.lock = threading.Lock()
        self.batches = 0  # flushes (Zenoh samples) so far
        self.records = 0  # records sent so far

    @property
    def held(self) -> int:
        """Records received and not sent yet."""
        return len(self._held)

    def add(self, records: list[T], now_ns: int) -> None:
        """Records just received (host ns ``now_ns``): hold them, or send what is due."""
        if not records:
            return
        with self.lock:
            self._held.extend(records)
            if self._due(now_ns):
                self._flush()

    def on_pose(self, pose_recv_ns: int) -> None:
        """A pose received by the host at ``pose_recv_ns``: its answer goes out as soon as held."""
        with self.lock:
            if pose_recv_ns <= self._answered_ns:
                return  # a record at or after it was already sent
            self._poses.append(pose_recv_ns)
            if self._held and self._recv_ns(self._held[-1]) >= pose_recv_ns:
                self._flush()

    def poll(self, now_ns: int) -> None:
        """Nothing received for a while: send what has been held too long."""
        with self.lock:
            if self._held and self._due(now_ns):
                self._flush()

    def flush(self) -> None:
        """Send everything held (at stop)."""
        with self.lock:
            if self._held:
                self._flush()

    def _due(self, now_ns: int) -> bool:
        last = self._recv_ns(self._held[-1])
        return ((bool(self._poses) and last >= min(self._poses))
                or len(self._held) >= self.max_records
                or now_ns - self._recv_ns(self._held[0]) >= self.max_hold_ns)

    def _flush(self) -> None:
        out, self._held = self._held, []
        self._answered_ns = max(self._answered_ns, self._recv_ns(out[-1]))
        if self._poses:
            self._poses = [t for t in self._poses if t > self._answered_ns]
        self.batches += 1
        self.records += len(out)
        self._send(out)


__all__ = ["MAX_HOLD_NS", "MAX_RECORDS", "PoseAlignedOutbox"]
