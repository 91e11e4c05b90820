"""The columnar protobuf codec is wire-identical to the upb runtime, both ways."""

from __future__ import annotations

import numpy as np

from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.recording.replay import ColumnCodec


def _forces(n: int, rng: np.random.Generator) -> list[pb.Force]:
    out = []
    for i in range(n):
        m = pb.Force(estimator="kf", seq=int(rng.integers(0, 2**32)),
                     source_time_ns=int(rng.integers(-2**62, 2**62)),
                     recv_time_ns=int(rng.integers(0, 2**62)) if i % 7 else 0,
                     fz_mes_n=float(rng.normal()) if i % 5 else (-0.0 if i % 2 else 0.0),
                     fz_comp_n=float(rng.normal() * 1e3), a_mm_s2=float(rng.normal() * 1e4),
                     m_tool_kg=4.5, tared=bool(i % 3), late=bool(i % 11 == 0),
                     time_ns=int(rng.integers(0, 2**62)), fz_cal_n=float(rng.normal()))
        out.append(m)
    return out


def test_encoding_matches_upb_byte_for_byte() -> None:
    rng = np.random.default_rng(1)
    msgs = _forces(500, rng)
    cols: dict[str, object] = {f.name: np.array([getattr(m, f.name) for m in msgs])
                               for f in pb.Force.DESCRIPTOR.fields if f.name != "estimator"}
    cols["estimator"] = "kf"
    buf, offs = ColumnCodec(pb.Force.DESCRIPTOR).encode_bytes(len(msgs), cols)
    for i, m in enumerate(msgs):
        assert bytes(buf[offs[i]:offs[i + 1]]) == m.SerializeToString(), i


def test_repeated_doubles_and_explicit_presence() -> None:
    poses = [pb.Pose(seq=i + 1, z_mm=600.0 - i, joints_deg=[1.0 * i, 2.0, 3.0, 4.0, 5.0, 6.0],
                     rapid_running=True) for i in range(20)]
    cols = {"seq": np.arange(1, 21), "z_mm": 600.0 - np.arange(20.0),
            "joints_deg": np.array([list(p.joints_deg) for p in poses]),
            "rapid_running": np.ones(20, bool)}
    buf, offs = ColumnCodec(pb.Pose.DESCRIPTOR).encode_bytes(20, cols)
    assert all(bytes(buf[offs[i]:offs[i + 1]]) == poses[i].SerializeToString() for i in range(20))
    peaks = [pb.Peak(cycle=1, peak_force_n=5.0), pb.Peak(cycle=2, reference_force_n=0.0)]
    pres = {"reference_force_n": np.array([False, True])}
    pbuf, po = ColumnCodec(pb.Peak.DESCRIPTOR).encode_bytes(
        2, {"cycle": np.array([1, 2]), "peak_force_n": np.array([5.0, 0.0]),
            "reference_force_n": np.array([0.0, 0.0])}, pres)
    assert bytes(pbuf[po[0]:po[1]]) == peaks[0].SerializeToString()
    assert bytes(pbuf[po[1]:po[2]]) == peaks[1].SerializeToString()


def test_decoding_matches_upb_for_mixed_layouts() -> None:
    rng = np.random.default_rng(2)
    msgs = []
    for i in range(3000):  # seq lengths 1..3 bytes, zero doubles omitted, flags on/off
        msgs.append(pb.Wrench(seq=i * 7, source_time_ns=10**18 + i, recv_time_ns=10**18 + 2 * i,
                              ft_sequence=i * 7, status=(i % 97 == 0) * 0x00020000,
                              fx_n=float(rng.normal()) if i % 13 else 0.0,
                              force_n=float(rng.normal() * 100), saturated=i % 97 == 0,
                              gap_before=int(i % 501 == 0)))
    data = [m.SerializeToString() for m in msgs]
    buf = np.frombuffer(b"".join(data), dtype=np.uint8)
    offs = np.cumsum([0] + [len(d) for d in data])
    names = ["seq", "source_time_ns", "recv_time_ns", "ft_sequence", "status", "fx_n",
             "force_n", "saturated", "gap_before"]
    cols = ColumnCodec(pb.Wrench.DESCRIPTOR).decode(buf, offs[:-1], offs[1:], names)
    for nm in names:
        want = np.array([getattr(m, nm) for m in msgs])
        assert np.array_equal(cols[nm], want), nm
