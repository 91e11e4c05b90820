"""Messages cross process boundaries (the campaign's workers) by pickle."""

from __future__ import annotations

import pickle

from loadcomp.proto import egm_pb2
from loadcomp.proto import loadcomp_pb2 as pb


def test_messages_pickle_as_their_bytes() -> None:
    s = pb.TestState(recv_time_ns=5, running=True, rate_cpm=100.0)
    back = pickle.loads(pickle.dumps([s, pb.NetFtConfig(filter_index=7)]))
    assert back[0] == s and type(back[0]) is pb.TestState
    assert back[1].filter_index == 7
    r = egm_pb2.EgmRobot()
    r.header.seqno = 3  # a nested message type (EgmHeader) inside
    assert pickle.loads(pickle.dumps(r)).header.seqno == 3
