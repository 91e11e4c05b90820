"""Configuration of the bus, the processing (estimators, compensator, peaks) and the services
(recorder, Foxglove bridge, run catalog, restart policies)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import Field, model_validator

from loadcomp.runtime.config_base import (
    LOCALHOST,
    Strict,
    read_secret,
)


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
        return read_secret(self.password_file, self.password_env)

    extra: dict[str, Any] = Field(
        default_factory=dict, description="raw Zenoh config keys (json5 paths) passed through"
    )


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
    calibration: Path | None = Field(
        None, description="the cell's calibration file (loadcomp calibrate): EGM period, "
        "load-cell gain and filter, compliance, arm mode, delays; overrides those fields")
    loadcell_filter_hz: float | None = Field(
        8.0, gt=0, description="Net F/T low-pass cutoff to invert (index 7 = 8 Hz); null: none"
    )
    loadcell_filter_stages: int = Field(
        1, ge=1, le=4, description="first-order sections of the box's low-pass (identified: "
        "loadcomp.calibration.identify.loadcell_filter), the cascade −3 dB at loadcell_filter_hz")
    loadcell_regularise_hz: float | None = Field(
        None, gt=0, description="each inverted section is followed by a first-order section at "
        "this cutoff, Hz (bounds the inversion's noise gain; null: exact inversion)")
    loadcell_rate_hz: float | None = Field(
        None, gt=0, description="the RDT rate the box must stream at, Hz (null: whatever it "
        "streams; a box at another rate is not compensated and the diag says so)")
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
    allow_uncalibrated: bool = Field(
        False, description="let `loadcomp run` start a real cell whose compensator is "
        "uncalibrated (loadcomp.runtime.preflight.calibration_gap), with a loud warning"
    )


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
    free_air_run: bool = Field(
        False, description="nothing under the tool (a free-air reference run, loadcomp run "
        "--free-air): the reference is 0 N and peaks are taken at the bottom when no truth is "
        "recorded")
    reference_u_rel: float = Field(0.0, ge=0, description="relative std. uncertainty of it")
    tolerance_kgf: float = Field(0.4, gt=0, description="pass/fail limit of the mean deviation")
    free_air_reference: Path | None = Field(
        None, description="free-air reference file (loadcomp free-air-reference FREE.mcap --out "
        "F): each peak also less the mean peak deviation of a free-air run of its step's motion "
        "(loadcomp.processing.free_air); relative to this file; null: none")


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


class CatalogSettings(Strict):
    """The run catalog (loadcomp.catalog): a database of every run's results, filled by
    ``loadcomp run`` when it ends and by ``loadcomp catalog add``. Credentials never live in the
    URL: ``password_env`` or ``password_file`` name where the database password is."""

    enabled: bool = Field(True, description="`loadcomp run` adds its recordings when it ends")
    url: str | None = Field(
        None,
        description="SQLAlchemy URL, e.g. postgresql+psycopg://loadcomp@db.lab/catalog "
        "(null: the SQLite file catalog.sqlite in recorder.directory)",
    )
    password_env: str | None = Field(
        None, description="environment variable holding the database password"
    )
    password_file: Path | None = Field(None, description="file holding the database password")
    test_object: str | None = Field(
        None,
        description="the object under test recorded with each run (e.g. TA22); null: the "
        "simulated cell's sim.test_object when the simulators run",
    )

    @model_validator(mode="after")
    def _no_password_in_url(self) -> CatalogSettings:
        if self.url is not None:
            from urllib.parse import urlsplit

            try:
                has_password = urlsplit(self.url).password is not None
            except ValueError:
                has_password = False
            if has_password:
                raise ValueError(
                    "catalog.url must not hold a password; put it in the file named by "
                    "catalog.password_file or the variable named by catalog.password_env"
                )
        return self

    def password(self) -> str | None:
        """The database password from the file or the environment (None: none given)."""
        return read_secret(self.password_file, self.password_env)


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
    "accel_ingest",
    "rws_supervisor",
    "estimator",
    "compensator",
    "recorder",
    "foxglove_bridge",
)
OPTIONAL_SERVICES = ("foxglove_bridge", "accel_ingest")
"""Off unless ``services.<name>`` is given in the file."""


def _default_services() -> dict[str, ServiceSettings]:
    return {name: _service_default(name) for name in SERVICE_NAMES}


def _service_default(name: str) -> ServiceSettings:
    return ServiceSettings.model_validate({"enabled": name not in OPTIONAL_SERVICES})
