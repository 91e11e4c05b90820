"""ABB EGM position stream: encode ``EgmRobot`` (simulator side) and decode it (ingest side).

Wire format: one serialized ``abb.egm.EgmRobot`` (proto2, ``schemas/egm.proto``) per UDP datagram.
Units on the wire: positions mm, joints degrees, quaternion (u0..u3) = (w, x, y, z), feedback time
(sec, usec) since 1970, header ``tm`` in ms.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from google.protobuf.message import DecodeError

from loadcomp.proto import egm_pb2, loadcomp_pb2

EgmRobot = egm_pb2.EgmRobot


class MalformedDatagram(ValueError):
    """The bytes are not a usable message; the ingest counts and skips it."""


@dataclass(frozen=True, slots=True)
class RobotFrame:
    """What the simulator puts in one ``EgmRobot`` (mm, degrees, ns)."""

    seqno: int
    tm_ms: int
    time_ns: int
    x_mm: float
    y_mm: float
    z_mm: float
    planned_x_mm: float
    planned_y_mm: float
    planned_z_mm: float
    joints_deg: Sequence[float]
    planned_joints_deg: Sequence[float]
    quaternion: tuple[float, float, float, float] = (0.0, 0.0, 1.0, 0.0)  # tool pointing down
    euler_deg: tuple[float, float, float] = (180.0, 0.0, 180.0)
    motors_on: bool = True
    rapid_running: bool = True
    mci_running: bool = True
    utilization_rate: float = 12.0
    move_index: int = 0


def cycle_tm_ms(k: int, period_ns: int, boot_ms: int) -> int:
    """Header ``tm`` of EGM cycle ``k``: the controller's ms clock, which read ``boot_ms`` at
    cycle 0 and advances by the cycle (``period_ns``), floored to whole ms, modulo 2^32."""
    return (boot_ms + k * period_ns // 1_000_000) % (1 << 32)


def _fill_pose(pose: egm_pb2.EgmPose, x: float, y: float, z: float, f: RobotFrame) -> None:
    pose.pos.x, pose.pos.y, pose.pos.z = x, y, z
    w, qx, qy, qz = f.quaternion
    pose.orient.u0, pose.orient.u1, pose.orient.u2, pose.orient.u3 = w, qx, qy, qz
    pose.euler.x, pose.euler.y, pose.euler.z = f.euler_deg


def encode_robot(f: RobotFrame) -> bytes:
    """Serialize one ``EgmRobot`` DATA message as an IRC5 sends it."""
    m = EgmRobot()
    m.header.seqno = f.seqno % (1 << 32)
    m.header.tm = f.tm_ms % (1 << 32)
    m.header.mtype = egm_pb2.EgmHeader.MSGTYPE_DATA
    sec, usec = divmod(f.time_ns // 1000, 1_000_000)
    for part, (x, y, z, joints) in (
        (m.feedBack, (f.x_mm, f.y_mm, f.z_mm, f.joints_deg)),
        (m.planned, (f.planned_x_mm, f.planned_y_mm, f.planned_z_mm, f.planned_joints_deg)),
    ):
        part.joints.joints.extend(joints)
        _fill_pose(part.cartesian, x, y, z, f)
        part.time.sec, part.time.usec = sec, usec
    on = egm_pb2.EgmMotorState.MOTORS_ON if f.motors_on else egm_pb2.EgmMotorState.MOTORS_OFF
    m.motorState.state = on
    m.mciState.state = (
        egm_pb2.EgmMCIState.MCI_RUNNING if f.mci_running else egm_pb2.EgmMCIState.MCI_STOPPED
    )
    m.mciConvergenceMet = True
    m.rapidExecState.state = (
        egm_pb2.EgmRapidCtrlExecState.RAPID_RUNNING
        if f.rapid_running
        else egm_pb2.EgmRapidCtrlExecState.RAPID_STOPPED
    )
    m.testSignals.signals.extend([0.0] * 6)
    m.measuredForce.fcActive = False
    m.measuredForce.force.extend([0.0] * 6)
    m.utilizationRate = f.utilization_rate
    m.moveIndex = f.move_index
    m.CollisionInfo.collsionTriggered = False
    m.CollisionInfo.collDetQuota.extend([0.0] * 6)
    m.RAPIDfromRobot.digVal = False
    return m.SerializeToString()


_ACCEPTED_MTYPES = (egm_pb2.EgmHeader.MSGTYPE_UNDEFINED, egm_pb2.EgmHeader.MSGTYPE_DATA)


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def decode_robot(datagram: bytes, recv_time_ns: int, recv_mono_ns: int) -> loadcomp_pb2.Pose:
    """Decode an ``EgmRobot`` datagram into a :class:`Pose`; raise :class:`MalformedDatagram`.

    Required (else malformed): a parseable message; ``header.seqno``; ``header.mtype`` absent,
    UNDEFINED or DATA (an ``EgmSensor`` COMMAND/CORRECTION sent to the wrong port parses as an
    ``EgmRobot`` too); ``feedBack.cartesian.pos`` with x, y, z. Everything else is taken when
    present, complete and finite (else left at 0). Whether the numbers are plausible — the feedback
    position finite and inside the workspace, for one — is the ingest's judgement
    (:mod:`loadcomp.protocols.plausibility`), not the decoder's.
    ``recv_time_ns``: host wall clock at receive, ns; ``recv_mono_ns``: host monotonic clock, ns.
    """
    return decode_robot_tm(datagram, recv_time_ns, recv_mono_ns)[0]


def decode_robot_tm(
    datagram: bytes, recv_time_ns: int, recv_mono_ns: int
) -> tuple[loadcomp_pb2.Pose, bool]:
    """:func:`decode_robot`, and whether the header carried ``tm`` (the controller's ms clock)."""
    m = EgmRobot()
    try:
        m.ParseFromString(datagram)
    except (DecodeError, RuntimeError, ValueError, TypeError) as err:
        raise MalformedDatagram(f"not an EgmRobot message: {err}") from None
    if not m.HasField("header") or not m.header.HasField("seqno"):
        raise MalformedDatagram("EgmRobot without header.seqno")
    if m.header.mtype not in _ACCEPTED_MTYPES:
        raise MalformedDatagram(f"EgmRobot header.mtype {m.header.mtype} is not DATA")
    fb = m.feedBack
    if not (m.HasField("feedBack") and fb.HasField("cartesian") and fb.cartesian.HasField("pos")):
        raise MalformedDatagram("EgmRobot without feedBack.cartesian.pos")
    pos = fb.cartesian.pos
    if not pos.IsInitialized():
        raise MalformedDatagram("EgmRobot feedBack.cartesian.pos lacks x, y or z")
    p = loadcomp_pb2.Pose(
        seq=m.header.seqno,
        recv_time_ns=recv_time_ns,
        recv_mono_ns=recv_mono_ns,
        robot_tm_ms=m.header.tm,
        mtype=m.header.mtype,
        x_mm=pos.x,
        y_mm=pos.y,
        z_mm=pos.z,
    )
    if fb.HasField("time") and fb.time.IsInitialized() and fb.time.usec < 1_000_000:
        ns = fb.time.sec * 1_000_000_000 + fb.time.usec * 1000
        if ns < 1 << 63:
            p.source_time_ns = ns
    q = fb.cartesian.orient
    if fb.cartesian.HasField("orient") and q.IsInitialized() and _finite(q.u0, q.u1, q.u2, q.u3):
        p.qw, p.qx, p.qy, p.qz = q.u0, q.u1, q.u2, q.u3
    if _finite(*fb.joints.joints):
        p.joints_deg.extend(fb.joints.joints)
    pl = m.planned
    if pl.HasField("cartesian"):
        pp, pq = pl.cartesian.pos, pl.cartesian.orient
        if pl.cartesian.HasField("pos") and pp.IsInitialized() and _finite(pp.x, pp.y, pp.z):
            p.planned_x_mm, p.planned_y_mm, p.planned_z_mm = pp.x, pp.y, pp.z
        if pl.cartesian.HasField("orient") and pq.IsInitialized() and _finite(
            pq.u0, pq.u1, pq.u2, pq.u3
        ):
            p.planned_qw, p.planned_qx, p.planned_qy, p.planned_qz = pq.u0, pq.u1, pq.u2, pq.u3
    if _finite(*pl.joints.joints):
        p.planned_joints_deg.extend(pl.joints.joints)
    if m.HasField("motorState"):
        p.motors_on = m.motorState.state == egm_pb2.EgmMotorState.MOTORS_ON
    if m.HasField("mciState"):
        p.mci_state = m.mciState.state
    if m.HasField("rapidExecState"):
        p.rapid_running = (
            m.rapidExecState.state == egm_pb2.EgmRapidCtrlExecState.RAPID_RUNNING
        )
    if m.HasField("utilizationRate") and _finite(m.utilizationRate):
        p.utilization_pct = m.utilizationRate
    if m.HasField("moveIndex"):
        p.move_index = m.moveIndex
    return p, m.header.HasField("tm")
