"""Run abb-robot-client's EGM receiver in its own process; print what it decodes as JSON lines.

    python -m tests.protocols.abb_egm_probe PORT COUNT TIMEOUT_S

Its own process because abb_robot_client ships its own generated ``egm.proto`` module, which cannot
share a descriptor pool with ours. ``EGM(port)`` binds ``('', port)``: ``socket.socket.bind`` is
wrapped here so that '' becomes 127.0.0.1 (traffic stays on loopback). The first line reports the
bound address; then one line per message, and a final ``{"done": n}``.
"""

from __future__ import annotations

import json
import socket
import sys
import time
from typing import Any

_bind = socket.socket.bind


def _loopback_bind(self: socket.socket, address: Any) -> None:
    if isinstance(address, tuple) and address and address[0] in ("", "0.0.0.0"):
        address = ("127.0.0.1", *address[1:])
    _bind(self, address)


socket.socket.bind = _loopback_bind  # type: ignore[method-assign,assignment]


def main(argv: list[str]) -> int:
    from abb_robot_client.egm import EGM

    port, count, timeout_s = int(argv[0]), int(argv[1]), float(argv[2])
    egm = EGM(port=port)
    print(json.dumps({"bound": list(egm.socket.getsockname())}), flush=True)
    n = 0
    deadline = time.monotonic() + timeout_s
    while n < count and time.monotonic() < deadline:
        ok, state = egm.receive_from_robot(0.2)
        if not ok:
            continue
        m = state.robot_message
        pos, quat = state.cartesian
        ppos, pquat = state.cartesian_planned
        print(json.dumps({
            "seqno": m.header.seqno,
            "tm": m.header.tm,
            "mtype": m.header.mtype,
            "pos": [float(v) for v in pos],
            "quat": [float(v) for v in quat],
            "planned_pos": [float(v) for v in ppos],
            "planned_quat": [float(v) for v in pquat],
            "joints": [float(v) for v in state.joint_angles],
            "planned_joints": [float(v) for v in state.joint_angles_planned],
            "time_us": m.feedBack.time.sec * 1_000_000 + m.feedBack.time.usec,
            "rapid_running": bool(state.rapid_running),
            "motors_on": bool(state.motors_on),
            "mci_state": m.mciState.state,
            "utilization": m.utilizationRate,
            "move_index": state.move_index,
            "measured_force": None if state.measured_force is None else list(state.measured_force),
        }), flush=True)
        n += 1
    print(json.dumps({"done": n}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
