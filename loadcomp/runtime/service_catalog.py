"""What each service consumes and produces (topics relative to the cell prefix)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class ServiceSpec:
    name: str
    summary: str
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]


CATALOG: dict[str, ServiceSpec] = {
    s.name: s
    for s in (
        ServiceSpec(
            "router", "Zenoh router of the cell (the other services connect to it)", (), ()
        ),
        ServiceSpec(
            "robot_sim",
            "simulated IRC5: EgmRobot over UDP, RWS 1.0 over HTTP",
            ("sim/epoch",),
            ("udp:EgmRobot → egm_ingest", "http:RWS", "sim/truth"),
        ),
        ServiceSpec(
            "netft_sim",
            "simulated ATI Net F/T: RDT over UDP, /netftapi2.xml",
            ("sim/epoch", "udp:RDT requests"),
            ("udp:RDT records", "http:netftapi2.xml"),
        ),
        ServiceSpec(
            "egm_ingest",
            "EGM datagrams → poses (gaps, garbage, stale counted)",
            ("udp:EgmRobot",),
            ("robot/pose",),
        ),
        ServiceSpec(
            "netft_ingest",
            "RDT streaming control and records → wrenches",
            ("udp:RDT records", "http:netftapi2.xml", "robot/pose"),
            ("ft/wrenches",),
        ),
        ServiceSpec(
            "accel_ingest",
            "tool accelerometer (Phidgets MOT1100 on a VINT hub, or the simulated cell's) → "
            "readings (range, clock, stale checked)",
            ("usb:phidget22 Accelerometer", "sim/epoch"),
            ("ref/accel",),
        ),
        ServiceSpec(
            "rws_supervisor",
            "polls the RAPID test flag and parameters over RWS",
            ("http:RWS",),
            ("test/state",),
        ),
        ServiceSpec(
            "estimator",
            "tool acceleration from the poses, every configured estimator",
            ("robot/pose", "ft/wrenches", "test/state", "ref/accel"),
            ("estimates",),
        ),
        ServiceSpec(
            "compensator",
            "tare, delay matching, F_comp = F_mes + a·m_tool, peaks",
            ("ft/wrenches", "estimates", "robot/pose", "test/state"),
            ("forces", "peak/<estimator>"),
        ),
        ServiceSpec(
            "recorder",
            "every message → MCAP (protobuf, schemas embedded)",
            ("**",),
            ("file:recordings/*.mcap",),
        ),
        ServiceSpec(
            "foxglove_bridge",
            "Foxglove WebSocket server relaying the live topics",
            ("**",),
            ("ws://127.0.0.1:8765",),
        ),
    )
}
