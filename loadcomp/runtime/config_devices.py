"""Configuration of the cell's devices and their ingest: the IRC5 (EGM, RWS), the Net F/T, the
plausibility limits, and the simulators that stand in for them."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Literal

from pydantic import Field, model_validator

from loadcomp.runtime.config_base import (
    ABB_DEFAULT_RWS_PASSWORD,
    LOCALHOST,
    MissingSecretError,
    Secret,
    Strict,
)


class RobotEndpoint(Strict):
    """The robot controller (IRC5) as the PC sees it."""

    host: str = LOCALHOST
    rws_port: int = Field(8080, ge=1, le=65535, description="RWS HTTP port (80 on a real IRC5)")
    rws_user: str = "Default User"
    rws_password_env: str = Field(
        "LOADCOMP_RWS_PASSWORD", description="environment variable with the RWS password"
    )
    rws_password_file: Path | None = Field(None, description="file holding the RWS password")
    rws_version: Literal[1, 2] = Field(
        1, description="1: IRC5 (HTTP, digest); 2: OmniCore (HTTPS, basic auth)"
    )
    rws_verify: bool = Field(True, description="RWS 2.0: verify the controller's TLS certificate")
    rws_ca_file: Path | None = Field(
        None, description="RWS 2.0: CA bundle (e.g. the controller's self-signed certificate)"
    )

    def rws_password(self, *, simulated: bool) -> Secret:
        """The RWS password: from ``rws_password_file`` (OSError if unreadable), else the
        environment variable ``rws_password_env`` (unset or empty: not given), else, for the
        ``simulated`` cell only, ABB's factory default; a real cell without one raises
        :class:`MissingSecretError`."""
        if self.rws_password_file is not None:
            return Secret(self.rws_password_file.read_text().strip(),
                          f"file {self.rws_password_file}")
        value = os.environ.get(self.rws_password_env, "")
        if value:
            return Secret(value, f"environment variable {self.rws_password_env}")
        if simulated:
            return Secret(ABB_DEFAULT_RWS_PASSWORD, "the simulated cell's default (robot_sim)")
        raise MissingSecretError(
            f"no RWS password for {self.rws_user!r} on {self.host}: ${self.rws_password_env} is "
            "not set and robot.rws_password_file is not given (ABB's factory default is used "
            "only with the simulated cell, services.robot_sim)"
        )


class NetFtEndpoint(Strict):
    """The ATI Net F/T box."""

    host: str = LOCALHOST
    rdt_port: int = Field(49152, ge=1, le=65535)
    http_port: int = Field(8081, ge=0, le=65535, description="netftapi2.xml web server (0: none)")


class EgmLimits(Strict):
    """What an EGM sample may be and still be the robot's (``egm_ingest.limits``).

    Defaults fit an IRB 6620 (2.2 m reach) on an IRC5 streaming every 4 ms; a sample outside them
    is counted as implausible and dropped (:mod:`loadcomp.protocols.plausibility`).
    """

    workspace_min_mm: tuple[float, float, float] = Field(
        (-2600.0, -2600.0, -1000.0), description="feedback x, y, z lower bounds (base frame), mm"
    )
    workspace_max_mm: tuple[float, float, float] = Field(
        (2600.0, 2600.0, 3200.0), description="feedback x, y, z upper bounds (base frame), mm"
    )
    max_speed_mm_s: float = Field(5000.0, gt=0, description="largest TCP speed, mm/s")
    max_accel_mm_s2: float = Field(50_000.0, gt=0, description="largest TCP acceleration, mm/s²")
    step_margin_mm: float = Field(
        0.1, ge=0, description="position noise allowed on top of the speed/acceleration bounds, mm"
    )
    cycle_ms: float = Field(
        4.0, gt=0, description="EGM cycle: header tm advances this much per seqno, ms"
    )
    tm_tolerance_ms: float = Field(
        2.0, ge=0, description="tm may differ from seqno × cycle_ms by this (+ 2 %), ms"
    )
    max_ahead_ms: float = Field(
        50.0, gt=0,
        description="a sample may claim to be at most this much newer than the host clock has "
        "advanced since the last one, ms",
    )
    max_datagram_bytes: int = Field(
        2048, ge=64, description="larger datagrams are not parsed (an EgmRobot is < 1 kB)"
    )
    forget_after_ms: float = Field(
        1000.0, gt=0, description="after this much silence the stream may start over anywhere "
        "(a restarted controller), ms",
    )

    @model_validator(mode="after")
    def _check(self) -> EgmLimits:
        if any(lo >= hi for lo, hi in zip(self.workspace_min_mm, self.workspace_max_mm,
                                          strict=True)):
            raise ValueError("workspace_min_mm must be below workspace_max_mm on every axis")
        return self


class EgmIngestSettings(Strict):
    bind_host: str = LOCALHOST
    port: int = Field(6510, ge=1, le=65535, description="UDP port the controller sends EgmRobot to")
    robot_address: str | None = Field(
        LOCALHOST, description="accept datagrams only from this address (null: any)"
    )
    stale_ms: float = Field(50.0, gt=0)
    reorder_window: int = Field(
        1024, ge=1, description="a seqno this far back is a late arrival, further a restart"
    )
    limits: EgmLimits = Field(default_factory=lambda: EgmLimits.model_validate({}))


class RdtLimits(Strict):
    """What an RDT record may be and still be the box's (``netft_ingest.limits``)."""

    rating_factor: float = Field(
        2.0, ge=1, description="readings beyond this × the transducer's rating (netftapi2.xml "
        "cfgmr) are implausible",
    )
    max_force_n: float = Field(
        5000.0, gt=0, description="force limit when the box's page gives no rating, N"
    )
    max_torque_nm: float = Field(
        500.0, gt=0, description="torque limit when the box's page gives no rating, N·m"
    )
    rate_tolerance: float = Field(
        0.005, gt=0, lt=0.5,
        description="ft_sequence must advance 7000/comrdtrate per record within this fraction "
        "(+1 tick)",
    )
    max_ahead_ms: float = Field(
        50.0, gt=0,
        description="a record may claim to be at most this much newer than the host clock has "
        "advanced since the last one, ms",
    )
    forget_after_ms: float = Field(
        1000.0, gt=0, description="after this much silence a new session need not continue the "
        "box's clock (a rebooted box), ms",
    )


class NetFtIngestSettings(Strict):
    bind_host: str = LOCALHOST
    local_port: int = Field(0, ge=0, le=65535, description="our UDP port (0: any free)")
    restart_after_ms: float = Field(100.0, gt=0, description="re-send start when silent this long")
    counts_per_force: float | None = Field(None, gt=0, description="override netftapi2.xml cfgcpf")
    counts_per_torque: float | None = Field(None, gt=0, description="override netftapi2.xml cfgcpt")
    force_axis: Literal["fx", "fy", "fz"] = "fz"
    force_sign: Literal[1, -1] = Field(-1, description="compression = force_sign * axis reading")
    force_unit: str = Field("N", description="unit of counts_per_force (box without web server)")
    torque_unit: str = Field("N-m", description="unit of counts_per_torque (no web server)")
    rdt_rate_hz: int = Field(
        1000, ge=1, le=7000, description="the box's comrdtrate when it has no web server, Hz"
    )
    rdt_buffer_size: int = Field(
        40, ge=1, le=100, description="the box's comrdtbsiz when it has no web server"
    )
    bias_at_start: bool = Field(False, description="send the RDT software-bias command at start")
    rdt_mode: Literal["auto", "realtime", "buffered"] = Field(
        "auto",
        description="realtime: one record per datagram; buffered: the box's comrdtbsiz records "
        "per datagram (less CPU, up to comrdtbsiz−1 record periods more latency); auto: buffered "
        "above 1000 Hz",
    )
    page_poll_s: float = Field(
        1.0, ge=0, description="re-read netftapi2.xml this often, s (0: only at start)"
    )
    limits: RdtLimits = Field(default_factory=lambda: RdtLimits.model_validate({}))


class RapidVariables(Strict):
    """Names of the RAPID variables the test program keeps."""

    task: str = "T_ROB1"
    module: str = "CPRTest"
    running: str = "bTestRunning"
    depth: str = "nDepth"
    rate: str = "nRate"
    count: str = "nCount"
    step: str = "nStep"


class RwsSupervisorSettings(Strict):
    poll_hz: float = Field(20.0, gt=0, le=50)
    timeout_s: float = Field(1.0, gt=0)
    backoff_max_s: float = Field(5.0, gt=0)
    backoff_base_s: float = Field(0.1, gt=0, description="first retry delay after a failure, s")
    auth_retry_s: float = Field(
        5.0, gt=0, description="after a 401: re-read the password and retry this often, s"
    )
    refresh_every: int = Field(
        4, ge=2, description="every n-th poll reads the next parameter instead of the flag"
    )
    rapid: RapidVariables = Field(default_factory=RapidVariables)


ACCEL_SOURCES = ("sim", "phidget")
ACCEL_CLASSES = ("mot1100", "lab1k")


class AccelIngestSettings(Strict):
    """The tool accelerometer's ingest (services/accel_ingest.py) and its device."""

    source: Literal["sim", "phidget"] = Field(
        "sim", description="sim: the simulated cell's accelerometer; phidget: a Phidgets "
        "accelerometer (MOT1100_0) on a VINT hub, through the phidget22 package",
    )
    device_class: Literal["mot1100", "lab1k"] = Field(
        "mot1100", description="sim source: which accelerometer the simulated tool carries — "
        "mot1100 (Phidgets MOT1100, 100 Hz) or lab1k (a 1 kHz DC-coupled MEMS accelerometer, "
        "ADXL355 class; loadcomp.sim.instruments.ACCEL_CLASSES)",
    )
    data_interval_ms: int = Field(
        10, ge=1, le=1000, description="phidget: the channel's DataInterval, ms (MOT1100: at "
        "least 10 ms, checked against the device's MinDataInterval at attach)",
    )
    attach_timeout_ms: int = Field(5000, ge=1, description="phidget: openWaitForAttachment, ms")
    serial_number: int = Field(-1, ge=-1, description="phidget: VINT hub serial (-1: any)")
    hub_port: int = Field(-1, ge=-1, le=5, description="phidget: VINT hub port (-1: any)")
    range_g: float = Field(
        8.0, gt=0, description="readings beyond ±this on any axis are implausible, g (MOT1100: "
        "±8 g full scale)",
    )
    max_ahead_ms: float = Field(
        200.0, gt=0, description="a device timestamp further ahead of the arrival times than "
        "this (since the last accepted reading) is implausible, ms",
    )
    stale_ms: float = Field(100.0, gt=0, description="silence after which the stream is stale")


class SimFaults(Strict):
    """Fault injection of a simulator (tests): seeded datagram loss."""

    drop_fraction: float = Field(0.0, ge=0, lt=1, description="fraction of datagrams not sent")
    seed: int = Field(0, description="seed of the (pure, per-sequence-number) drop decision")


class RobotSimSettings(Strict):
    """The simulated IRC5 (services/robot_sim.py)."""

    start_seqno: int = Field(
        0, ge=0, lt=1 << 32, description="EGM seqno of cycle 0 (near 2^32: test the wrap)"
    )
    rws_max_sessions: int = Field(70, ge=1, description="RWS session pool size")
    rws_delay_s: float = Field(0.0, ge=0, description="RWS response delay (slow controller), s")
    rws_tls_cert: Path | None = Field(None, description="RWS 2.0: server certificate (PEM)")
    rws_tls_key: Path | None = Field(None, description="RWS 2.0: server private key (PEM)")
    faults: SimFaults = Field(default_factory=lambda: SimFaults.model_validate({}))


class NetFtSimSettings(Strict):
    """The simulated Net F/T box (services/netft_sim.py)."""

    faults: SimFaults = Field(default_factory=lambda: SimFaults.model_validate({}))
