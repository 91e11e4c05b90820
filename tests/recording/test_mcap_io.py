"""The fast MCAP writer and reader: files any reader decodes, the same data back."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from mcap.reader import make_reader

from loadcomp.analysis.simulate import Outputs, write_recording
from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.recording.mcapio import file_info
from loadcomp.recording.replay import ChannelColumns, ColumnCodec, FastWriter, read_file
from tests.mcap_check import decode_with_embedded_schemas


def _chans() -> dict[str, ChannelColumns]:
    out = {}
    spec = (("cell1/robot/pose", pb.Pose.DESCRIPTOR, 500, 4),
            ("cell1/ft/wrench", pb.Wrench.DESCRIPTOR, 2000, 1))
    for i, (topic, desc, n, step) in enumerate(spec):
        lt = (10**18 + np.arange(n) * step * 1_000_000 + 37 * i).astype(np.int64)
        cols = {"seq": np.arange(1, n + 1), "recv_time_ns": lt,
                ("z_mm" if i == 0 else "force_n"): np.linspace(0, 1, n)}
        buf, offs = ColumnCodec(desc).encode_bytes(n, cols)
        ch = ChannelColumns.from_payloads(topic, desc.full_name, lt, buf, offs)
        ch.channel_id = i + 1
        ch.file_pos[:] = np.arange(n) * 2 + i
        out[topic] = ch
    return out


def test_written_files_are_read_back_by_mcap_and_by_the_fast_reader(tmp_path: Path) -> None:
    path = tmp_path / "x.mcap"
    chans = _chans()
    write_recording(path, chans, Outputs([], {}), metadata={"pipeline": {"a": "b"}})
    with open(path, "rb") as f:
        msgs = list(make_reader(f).iter_messages())
    assert len(msgs) == 2500
    times = [m.log_time for _s, _c, m in msgs]
    assert times == sorted(times)
    dec = decode_with_embedded_schemas(path)
    assert [m.seq for _, _, m in dec["cell1/robot/pose"]] == list(range(1, 501))
    info = file_info(path)
    assert info.messages == 2500 and "pipeline" in info.metadata
    src = read_file(path, keep_chunks=True)
    for topic, ch in chans.items():
        back = src.channels[topic]
        assert np.array_equal(back.log_time, ch.log_time)
        assert [back.payload(i) for i in range(len(back))] == \
            [ch.payload(i) for i in range(len(ch))]
    # copying its chunks verbatim gives the same messages again
    out = tmp_path / "copy.mcap"
    w = FastWriter(out)
    for topic, ch in src.channels.items():
        w.channel(topic, (pb.Pose if "pose" in topic else pb.Wrench).DESCRIPTOR, ch.channel_id)
    for c in src.chunks:
        w.copy_chunk(c)
    w.finish()
    assert decode_with_embedded_schemas(out).keys() == dec.keys()
    with open(out, "rb") as f:
        assert [m.data for _s, _c, m in make_reader(f).iter_messages()] == \
            [m.data for _s, _c, m in msgs]
