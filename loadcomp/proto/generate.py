"""Regenerate the Python protobuf modules from ``schemas/*.proto``.

    python -m loadcomp.proto.generate          # writes loadcomp/proto/*_pb2.py(i)
    python -m loadcomp.proto.generate --out D  # writes into D (the staleness test uses this)

Needs ``grpcio-tools`` (a test extra). The generated files are committed so a plain install needs no
compiler; ``tests/test_proto_generated.py`` fails when they are stale.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCHEMAS = ROOT / "schemas"
PROTO_FILES = ("egm.proto", "loadcomp.proto")


def generate(out_dir: Path) -> None:
    """Run protoc (from grpcio-tools) on every schema into ``out_dir``."""
    from grpc_tools import protoc  # type: ignore[import-untyped]

    out_dir.mkdir(parents=True, exist_ok=True)
    args = [
        "protoc",
        f"-I{SCHEMAS}",
        f"--python_out={out_dir}",
        f"--pyi_out={out_dir}",
        *(str(SCHEMAS / name) for name in PROTO_FILES),
    ]
    if protoc.main(args) != 0:
        raise SystemExit("protoc failed")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parent)
    generate(parser.parse_args(argv).out)


if __name__ == "__main__":
    main(sys.argv[1:])
