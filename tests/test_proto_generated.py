"""The committed protobuf modules match what `python -m loadcomp.proto.generate` produces now."""

from __future__ import annotations

from pathlib import Path

from loadcomp.proto import generate
from tests.helpers import ROOT


def test_generated_code_is_fresh(tmp_path: Path) -> None:
    generate.generate(tmp_path)
    committed = ROOT / "loadcomp" / "proto"
    produced = sorted(p.name for p in tmp_path.iterdir())
    assert produced == ["egm_pb2.py", "egm_pb2.pyi", "loadcomp_pb2.py", "loadcomp_pb2.pyi"]
    for name in produced:
        assert (tmp_path / name).read_text() == (committed / name).read_text(), (
            f"loadcomp/proto/{name} is stale: run `python -m loadcomp.proto.generate`"
        )


def test_egm_schema_is_proto2_in_abbs_package() -> None:
    from loadcomp.proto import egm_pb2

    fd = egm_pb2.DESCRIPTOR
    assert fd.name == "egm.proto" and fd.package == "abb.egm"
    assert (ROOT / "schemas" / "egm.proto").read_text().count('syntax = "proto2"') == 1
    robot = egm_pb2.EgmRobot.DESCRIPTOR
    numbers = {f.name: f.number for f in robot.fields}
    assert numbers == {
        "header": 1, "feedBack": 2, "planned": 3, "motorState": 4, "mciState": 5,
        "mciConvergenceMet": 6, "testSignals": 7, "rapidExecState": 8, "measuredForce": 9,
        "utilizationRate": 10, "moveIndex": 11, "CollisionInfo": 12, "RAPIDfromRobot": 13,
    }
