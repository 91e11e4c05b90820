"""``pipeline.yaml``: the one config model of a cell (pydantic v2).

Every section forbids unknown keys, so a typo is reported with its field path instead of being
ignored.
Validation also checks cross-field facts a single field cannot (ports that clash). What needs the
layers above — estimator names and parameters
(:func:`loadcomp.processing.estimation.check_estimators`), the simulated cell
(:func:`loadcomp.sim.cell_params`) — is checked by ``loadcomp check``/``run``
(:func:`loadcomp.commands.pipeline.load_pipeline`).
Addresses default to 127.0.0.1; credentials never live in the file (an environment variable or a
file path names where they are).
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

LOCALHOST = "127.0.0.1"


class Strict(BaseModel):
    """Base of every config section: unknown keys are errors."""

    model_config = ConfigDict(extra="forbid")


class ZenohSettings(Strict):
    """How the services reach each other.

    Default: one router on loopback (the meeting point) and every service a *peer* that also
    listens on a free loopback port; the router gossips the peers' locators, so each publisher
    sends straight to each subscriber (one TCP hop instead of two through the router: half the
    latency, and no router CPU per sample). ``mode: client`` routes everything through the router.
    """

    mode: Literal["client", "peer"] = Field(
        "peer", description="peer: direct links between services; client: all via the router"
    )
    router_listen: list[str] = Field(
        default_factory=lambda: [f"tcp/{LOCALHOST}:7447"],
        description="endpoints the router service listens on",
    )
    connect: list[str] = Field(
        default_factory=lambda: [f"tcp/{LOCALHOST}:7447"],
        description="endpoints every other service connects to",
    )
    listen: list[str] = Field(
        default_factory=lambda: [f"tcp/{LOCALHOST}:0"],
        description="peer mode: where each service accepts direct links (port 0: any free port)",
    )
    user: str | None = Field(None, description="Zenoh user/password authentication: user name")
    password_env: str | None = Field(None, description="environment variable holding the password")
    password_file: Path | None = Field(None, description="file holding the password")
    dictionary_file: Path | None = Field(
        None, description="router only: file of `user:password` lines it accepts"
    )
    tls_root_ca: Path | None = Field(None, description="CA certificate for tls/ endpoints")
    tls_certificate: Path | None = Field(None, description="router only: its TLS certificate")
    tls_private_key: Path | None = Field(None, description="router only: its TLS private key")

    def password(self) -> str | None:
        if self.password_file is not None:
            return self.password_file.read_text().strip()
        if self.password_env:
            return os.environ.get(self.password_env)
        return None

    extra: dict[str, Any] = Field(
        default_factory=dict, description="raw Zenoh config keys (json5 paths) passed through"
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

    def rws_password(self) -> str:
        """Read the password from the file or the environment; default ABB's ``robotics``."""
        if self.rws_password_file is not None:
            return self.rws_password_file.read_text().strip()
        return os.environ.get(self.rws_password_env, "robotics")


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


class EstimatorSpec(Strict):
    name: str
    params: dict[str, float | int | str | bool] = Field(default_factory=dict)
    delay_samples: float | None = Field(
        None, description="override the estimator's own delay used for matching"
    )

    @property
    def label(self) -> str:
        return self.name


class EstimatorSettings(Strict):
    ts_s: float = Field(0.004, gt=0, description="nominal EGM period, s")
    estimators: list[EstimatorSpec] = Field(
        default_factory=lambda: [EstimatorSpec(name="diff")], min_length=1
    )


class CompensatorSettings(Strict):
    """Calibration, tare, clocks and delay matching (see loadcomp.processing.compensation,
    loadcomp.processing.node)."""

    g_m_s2: float = Field(9.80665, gt=0)
    tare_window_s: float = Field(1.0, gt=0, description="free-air window before the test start")
    tare_margin_s: float = Field(0.1, ge=0, description="window ends this long before the start, s")
    tare_max_std_n: float = Field(1.0, gt=0, description="stationarity limit of the window")
    tare_max_motion_mm: float = Field(
        0.05, gt=0, description="largest pose z range (peak to peak) in the tare window, mm"
    )
    tool_mass_expected_kg: float | None = Field(
        None, gt=0, description="refuse a tare whose mass is further than the tolerance from this"
    )
    tool_mass_tolerance_kg: float = Field(0.5, gt=0)
    bound_ms: float = Field(200.0, gt=0, description="longest wait for the matching estimate")
    state_wait_ms: float = Field(
        100.0, gt=0, description="a tare applies this long after the test start (state latency)"
    )
    gain: float = Field(1.0, gt=0, description="load-cell static gain (reading / reference)")
    offset_n: float = 0.0
    calibration_csv: Path | None = Field(
        None,
        description="static spring-rate CSV: gain and compliance from it (loadcomp spring-rate)",
    )
    loadcell_filter_hz: float | None = Field(
        8.0, gt=0, description="Net F/T low-pass cutoff to invert (index 7 = 8 Hz); null: none"
    )
    loadcell_rate_hz: float = Field(1000.0, gt=0, description="RDT output rate, Hz")
    compliance_mm_per_kgf: float = Field(
        0.0, ge=0, description="arm compliance: true z = encoder z + C·F (0: no correction)"
    )
    compliance_table: list[tuple[float, float]] | None = Field(
        None, description="(force N, deflection mm) points; replaces compliance_mm_per_kgf"
    )
    align_clocks: bool = Field(True, description="map both streams' source clocks to the host's")
    clock_block_s: float = Field(1.0, gt=0, description="minimum-delay block length, s")
    clock_window_blocks: int = Field(30, ge=1, description="blocks in the clock fit window")
    delay_matching: bool = Field(True, description="pair force t with the estimate for t")


class PeakSettings(Strict):
    """Per-compression peaks (loadcomp.processing.peaks)."""

    hysteresis_mm: float = Field(5.0, gt=0, description="cycle detection hysteresis on pose z")
    close_after_s: float = Field(0.3, gt=0, description="a top with no new maximum this long")
    fit_half_window_s: float = Field(0.025, gt=0, description="local quadratic fit half-width")
    count_last: int = Field(30, ge=1, description="count the last N compressions of a step")
    skip_first: int = Field(30, ge=0, description="when the step count is unknown: skip these")
    free_air_threshold_n: float = Field(2.0, gt=0, description="reference peak below: free air")
    spring_rate_n_mm: float | None = Field(
        None, gt=0, description="reference = preload + rate·true depth when no truth is recorded"
    )
    preload_n: float = Field(0.0, ge=0)
    reference_u_rel: float = Field(0.0, ge=0, description="relative std. uncertainty of it")
    tolerance_kgf: float = Field(0.4, gt=0, description="pass/fail limit of the mean deviation")


class RecorderSettings(Strict):
    """The recorder: MCAP files, how they are cut, flushed and retried (services/recorder.py)."""

    directory: Path = Path("recordings")
    compression: Literal["zstd", "lz4", "none"] = "zstd"
    chunk_size: int = Field(1 << 20, gt=0, description="largest uncompressed chunk, bytes")
    flush_s: float = Field(
        1.0, gt=0, description="close the open chunk and fsync this often, s (what a kill loses)"
    )
    fsync: bool = Field(True, description="fsync at every flush (survives power loss)")
    split_runs: bool = Field(
        False,
        description="one file per test run (<run_id>.mcap beside the session file) instead of one "
        "file per session",
    )
    idle_files: bool = Field(
        True, description="with split_runs: keep what happens outside runs in the session file"
    )
    preroll_s: float = Field(
        2.0, ge=0, description="with split_runs: data before a run start copied into its file, s"
    )
    queue_max: int = Field(200_000, gt=0, description="receive queue bound (drops counted)")
    retry_s: float = Field(5.0, gt=0, description="after a write error, retry a new file every, s")


class FoxgloveBridgeSettings(Strict):
    """The Foxglove WebSocket server relaying the live Zenoh topics (services/foxglove_bridge)."""

    host: str = Field(LOCALHOST, description="address the WebSocket server binds")
    port: int = Field(8765, ge=0, le=65535, description="WebSocket TCP port (0: any free)")
    topics: list[str] = Field(
        default_factory=lambda: ["**"], description="key expressions under the cell prefix to relay"
    )
    queue_max: int = Field(100_000, gt=0, description="receive queue bound (drops counted)")


class ServiceSettings(Strict):
    enabled: bool = True
    restart: Literal["never", "on-failure"] = "on-failure"
    max_restarts: int = Field(5, ge=0)
    nice: int | None = Field(
        None, ge=-20, le=19,
        description="scheduling niceness of the process (higher yields the CPU to the others; "
        "below 0 needs CAP_SYS_NICE); default: see DEFAULT_NICE",
    )

    def niceness(self, name: str) -> int:
        """The niceness the service ``name`` runs at."""
        return self.nice if self.nice is not None else DEFAULT_NICE.get(name, 0)


DEFAULT_NICE = {"recorder": 10, "foxglove_bridge": 10}
"""Services off the latency path yield the CPU to it: the recorder and the bridge have queues and
catch up; ingest, estimation and compensation are never made to wait for them."""


SERVICE_NAMES = (
    "router",
    "robot_sim",
    "netft_sim",
    "egm_ingest",
    "netft_ingest",
    "rws_supervisor",
    "estimator",
    "compensator",
    "recorder",
    "foxglove_bridge",
)
OPTIONAL_SERVICES = ("foxglove_bridge",)  # off unless `services.<name>` is given in the file


def _default_services() -> dict[str, ServiceSettings]:
    return {name: _service_default(name) for name in SERVICE_NAMES}


def _service_default(name: str) -> ServiceSettings:
    return ServiceSettings.model_validate({"enabled": name not in OPTIONAL_SERVICES})


class PipelineConfig(Strict):
    """The whole ``pipeline.yaml``."""

    cell: str = Field("cell1", pattern=r"^[A-Za-z0-9_\-]+$", description="key-expression prefix")
    zenoh: ZenohSettings = Field(default_factory=ZenohSettings)
    services: dict[str, ServiceSettings] = Field(default_factory=_default_services)
    robot: RobotEndpoint = Field(default_factory=RobotEndpoint)
    netft: NetFtEndpoint = Field(default_factory=NetFtEndpoint)
    egm_ingest: EgmIngestSettings = Field(default_factory=EgmIngestSettings)
    netft_ingest: NetFtIngestSettings = Field(default_factory=NetFtIngestSettings)
    rws_supervisor: RwsSupervisorSettings = Field(default_factory=RwsSupervisorSettings)
    estimator: EstimatorSettings = Field(default_factory=EstimatorSettings)
    compensator: CompensatorSettings = Field(default_factory=CompensatorSettings)
    peaks: PeakSettings = Field(default_factory=PeakSettings)
    recorder: RecorderSettings = Field(default_factory=RecorderSettings)
    foxglove_bridge: FoxgloveBridgeSettings = Field(
        default_factory=lambda: FoxgloveBridgeSettings.model_validate({})
    )
    sim: dict[str, Any] = Field(
        default_factory=dict,
        description="the simulated cell (robot_sim, netft_sim, simulate): validated by "
        "loadcomp.sim.cell_params, which `loadcomp check` and `loadcomp run` call; nothing else "
        "reads it (the processing is blind to the simulator)",
    )
    robot_sim: RobotSimSettings = Field(default_factory=lambda: RobotSimSettings.model_validate({}))
    netft_sim: NetFtSimSettings = Field(default_factory=lambda: NetFtSimSettings.model_validate({}))

    @model_validator(mode="after")
    def _check(self) -> PipelineConfig:
        unknown = sorted(set(self.services) - set(SERVICE_NAMES))
        if unknown:
            raise ValueError(
                f"services: unknown service(s) {unknown}; expected any of {list(SERVICE_NAMES)}"
            )
        for name in SERVICE_NAMES:
            self.services.setdefault(name, _service_default(name))
        self._check_ports()
        return self

    def _check_ports(self) -> None:
        """Two sockets of one protocol on the same host and port cannot both work."""
        udp = {
            "egm_ingest.port": (self.egm_ingest.bind_host, self.egm_ingest.port),
            "netft.rdt_port": (self.netft.host, self.netft.rdt_port),
            "netft_ingest.local_port": (self.netft_ingest.bind_host, self.netft_ingest.local_port),
        }
        tcp = {
            "robot.rws_port": (self.robot.host, self.robot.rws_port),
            "netft.http_port": (self.netft.host, self.netft.http_port),
        }
        if self.services["foxglove_bridge"].enabled:
            tcp["foxglove_bridge.port"] = (self.foxglove_bridge.host, self.foxglove_bridge.port)
        for ep in self.zenoh.router_listen:
            hp = _endpoint_host_port(ep)
            if hp is not None:
                tcp[f"zenoh.router_listen[{ep}]"] = hp
        for proto, table in (("UDP", udp), ("TCP", tcp)):
            seen: dict[tuple[str, int], str] = {}
            for fld, (host, port) in table.items():
                if port == 0:
                    continue
                for (h, p), other in seen.items():
                    if p == port and (h == host or "0.0.0.0" in (h, host)):
                        raise ValueError(
                            f"port clash: {other} and {fld} both use {proto} port {port} on "
                            f"{host}; give each a different port"
                        )
                seen[(host, port)] = fld

    def key(self, *parts: str) -> str:
        """Zenoh key expression / MCAP topic under the cell prefix, e.g. ``cell1/robot/pose``."""
        return "/".join((self.cell, *parts))

    def enabled_services(self, only: Iterable[str] | None = None) -> list[str]:
        chosen = set(only) if only else None
        return [
            n for n in SERVICE_NAMES if self.services[n].enabled and (chosen is None or n in chosen)
        ]


def _endpoint_host_port(endpoint: str) -> tuple[str, int] | None:
    """``tcp/127.0.0.1:7447`` → ("127.0.0.1", 7447)."""
    hostport = endpoint.split("/", 1)[-1]
    host, _, port = hostport.rpartition(":")
    return (host.strip("[]"), int(port)) if port.isdigit() else None


class ConfigError(Exception):
    """pipeline.yaml is unreadable or invalid; the message names each field and the fix."""


def format_validation_error(err: ValidationError, source: str) -> str:
    lines = [f"{source}: {err.error_count()} problem(s)"]
    for e in err.errors():
        path = ".".join(str(p) for p in e["loc"]) or "(top level)"
        msg = e["msg"]
        if e["type"] == "extra_forbidden":
            msg = "unknown key; remove it or check its spelling"
        got = f" (got {e.get('input')!r})" if e["loc"] else ""
        lines.append(f"  {path}: {msg}{got}")
    return "\n".join(lines)


def parse_config(data: dict[str, Any] | None, source: str = "pipeline.yaml") -> PipelineConfig:
    try:
        return PipelineConfig.model_validate(data or {})
    except ValidationError as err:
        raise ConfigError(format_validation_error(err, source)) from None


def load_config(path: Path | str) -> PipelineConfig:
    """Read and validate a pipeline file; raise :class:`ConfigError` with a readable message."""
    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{p}: no such file") from None
    except yaml.YAMLError as err:
        raise ConfigError(f"{p}: not valid YAML: {err}") from None
    if data is not None and not isinstance(data, dict):
        raise ConfigError(f"{p}: the top level must be a mapping of sections")
    return parse_config(data, str(p))
