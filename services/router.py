"""Zenoh router of the cell: the other services connect to it (no zenohd needed)."""

from __future__ import annotations

import sys

from loadcomp.runtime.bus import open_session
from loadcomp.runtime.service import Service, run_service


def body(svc: Service) -> None:
    router = open_session(svc.cfg.zenoh, router=True)
    try:
        svc.ready()
        while not svc.wait(1.0):
            svc.publish_diag()
    finally:
        router.close()


def main(argv: list[str] | None = None) -> int:
    return run_service("router", body, argv)


if __name__ == "__main__":
    sys.exit(main())
