"""``pipeline.yaml``: the one config model of a cell (pydantic v2).

Every section forbids unknown keys, so a typo is reported with its field path instead of being
ignored.
Validation also checks cross-field facts a single field cannot (ports that clash). What needs the
layers above — estimator names and parameters
(:func:`loadcomp.processing.estimation.check_estimators`), the simulated cell
(:func:`loadcomp.sim.cell_params`) — is checked by ``loadcomp check``/``run``
(:func:`loadcomp.commands.pipeline.load_pipeline`).
Addresses default to 127.0.0.1; credentials never live in the file (an environment variable or a
file path names where they are). The default pipeline (the simulated cell) is the repo's
``pipeline.yaml``, shipped as package data (:func:`default_pipeline_text`).
"""

from __future__ import annotations

import ipaddress
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import yaml
from pydantic import Field, ValidationError, model_validator

from loadcomp.runtime.config_base import (
    ABB_DEFAULT_RWS_PASSWORD,
    DEFAULT_PIPELINE,
    LOCALHOST,
    MissingSecretError,
    Secret,
    Strict,
    default_pipeline_file,
    default_pipeline_text,
    read_secret,
)
from loadcomp.runtime.config_devices import (
    AccelIngestSettings,
    EgmIngestSettings,
    EgmLimits,
    NetFtEndpoint,
    NetFtIngestSettings,
    NetFtSimSettings,
    RapidVariables,
    RdtLimits,
    RobotEndpoint,
    RobotSimSettings,
    RwsSupervisorSettings,
    SimFaults,
)
from loadcomp.runtime.config_sections import (
    DEFAULT_NICE,
    OPTIONAL_SERVICES,
    SERVICE_NAMES,
    CatalogSettings,
    CompensatorSettings,
    EstimatorSettings,
    EstimatorSpec,
    FoxgloveBridgeSettings,
    PeakSettings,
    RecorderSettings,
    ServiceSettings,
    ZenohSettings,
    _default_services,
    _service_default,
)


class PipelineConfig(Strict):
    """The whole ``pipeline.yaml``."""

    cell: str = Field("cell1", pattern=r"^[A-Za-z0-9_\-]+$", description="key-expression prefix")
    zenoh: ZenohSettings = Field(default_factory=ZenohSettings)
    services: dict[str, ServiceSettings] = Field(default_factory=_default_services)
    robot: RobotEndpoint = Field(default_factory=RobotEndpoint)
    netft: NetFtEndpoint = Field(default_factory=NetFtEndpoint)
    egm_ingest: EgmIngestSettings = Field(default_factory=EgmIngestSettings)
    netft_ingest: NetFtIngestSettings = Field(default_factory=NetFtIngestSettings)
    accel_ingest: AccelIngestSettings = Field(
        default_factory=lambda: AccelIngestSettings.model_validate({}))
    rws_supervisor: RwsSupervisorSettings = Field(default_factory=RwsSupervisorSettings)
    estimator: EstimatorSettings = Field(default_factory=EstimatorSettings)
    compensator: CompensatorSettings = Field(default_factory=CompensatorSettings)
    peaks: PeakSettings = Field(default_factory=PeakSettings)
    recorder: RecorderSettings = Field(default_factory=RecorderSettings)
    catalog: CatalogSettings = Field(
        default_factory=lambda: CatalogSettings.model_validate({})
    )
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
        self._check_bind_hosts()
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

    def _check_bind_hosts(self) -> None:
        """An ingest socket listens on one interface: an IP address, never the wildcard (every
        interface: the office network too) nor a name or a placeholder left unset."""
        for fld, host in (("egm_ingest.bind_host", self.egm_ingest.bind_host),
                          ("netft_ingest.bind_host", self.netft_ingest.bind_host)):
            try:
                addr = ipaddress.ip_address(host)
            except ValueError:
                raise ValueError(
                    f"{fld}: {host!r} is not an IP address; set it to this PC's address on the "
                    "cell network (`ip -4 addr` lists them), or 127.0.0.1 for the simulated cell"
                ) from None
            if addr.is_unspecified:
                raise ValueError(
                    f"{fld}: {host} listens on every interface (the office network too); give "
                    "this PC's address on the cell network"
                )

    def rws_password(self) -> Secret:
        """The RWS password (see :meth:`RobotEndpoint.rws_password`); the factory default only
        when ``services.robot_sim`` is enabled."""
        return self.robot.rws_password(simulated=self.services["robot_sim"].enabled)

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


FILE_KEYS = (("compensator", "calibration"), ("compensator", "calibration_csv"),
             ("peaks", "free_air_reference"))
"""The settings that name a file: a relative name is relative to the pipeline file's folder."""


def resolve_files(data: dict[str, Any], base_dir: Path) -> dict[str, Any]:
    """``data`` (a parsed pipeline file) with the relative file names of :data:`FILE_KEYS`
    made absolute against ``base_dir`` (the pipeline file's folder): the services, started
    from any folder, read the files the pipeline file names."""
    for section, key in FILE_KEYS:
        sec = data.get(section)
        if isinstance(sec, dict) and isinstance(sec.get(key), str):
            path = Path(sec[key]).expanduser()
            if not path.is_absolute():
                sec[key] = str((base_dir / path).resolve())
    return data


def default_pipeline_data() -> dict[str, Any]:
    """The default pipeline file (the simulated cell) parsed, its file names absolute (the
    calibration file shipped beside it)."""
    with default_pipeline_file() as path:
        data = yaml.safe_load(path.read_text())
        return resolve_files(data, path.absolute().parent)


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
    return parse_config(resolve_files(data or {}, p.absolute().parent), str(p))


__all__ = [
    "ABB_DEFAULT_RWS_PASSWORD",
    "CatalogSettings",
    "CompensatorSettings",
    "ConfigError",
    "DEFAULT_NICE",
    "DEFAULT_PIPELINE",
    "EgmIngestSettings",
    "EgmLimits",
    "EstimatorSettings",
    "EstimatorSpec",
    "FILE_KEYS",
    "FoxgloveBridgeSettings",
    "LOCALHOST",
    "MissingSecretError",
    "NetFtEndpoint",
    "NetFtIngestSettings",
    "NetFtSimSettings",
    "OPTIONAL_SERVICES",
    "AccelIngestSettings",
    "PeakSettings",
    "PipelineConfig",
    "RapidVariables",
    "RdtLimits",
    "RecorderSettings",
    "RobotEndpoint",
    "RobotSimSettings",
    "RwsSupervisorSettings",
    "SERVICE_NAMES",
    "Secret",
    "ServiceSettings",
    "SimFaults",
    "Strict",
    "ZenohSettings",
    "default_pipeline_data",
    "default_pipeline_file",
    "default_pipeline_text",
    "format_validation_error",
    "load_config",
    "parse_config",
    "read_secret",
    "resolve_files",
]
