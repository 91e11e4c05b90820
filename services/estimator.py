"""estimator: ``<cell>/robot/pose`` → ``<cell>/estimate/<estimator>`` for every configured estimator.

Estimators run side by side on the same poses; the sample time is the pose's ``recv_time_ns`` (the
host receive time), the same field replay uses. Non-causal estimators are refused here.
"""

from __future__ import annotations

import sys

from loadcomp.estimation import EstimatorBank
from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.service import Service, run_service
from loadcomp.topics import ESTIMATE, POSE


def body(svc: Service) -> None:
    bank = EstimatorBank.from_settings(svc.cfg.estimator, live=True)
    pubs = {name: svc.publisher(ESTIMATE, name, type_name="loadcomp.Estimate") for name in bank.names}
    inbox = svc.inbox([POSE])
    svc.ready()
    pose = pb.Pose()
    while not svc.stopping:
        r = inbox.get(timeout=0.1)
        if r is not None:
            svc.diag.received += 1
            try:
                pose.ParseFromString(r.payload)
            except Exception as err:  # noqa: BLE001 - count, never crash
                svc.diag.malformed += 1
                svc.diag.error(f"pose: {err}")
                continue
            for est in bank.update(pose):
                pubs[est.estimator].put(est)
                svc.diag.published += 1
        svc.publish_diag()
    inbox.close()


def main(argv: list[str] | None = None) -> int:
    return run_service("estimator", body, argv)


if __name__ == "__main__":
    sys.exit(main())
