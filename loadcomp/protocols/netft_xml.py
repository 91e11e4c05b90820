"""The Net F/T box's ``/netftapi2.xml`` configuration page: render (simulator) and parse (ingest).

Fields used: ``cfgcpf``/``cfgcpt`` counts per force/torque unit, ``scfgfu``/``scfgtu`` unit strings,
``cfgfu``/``cfgtu`` unit codes (force 1 lbf, 2 N, 3 klbf, 4 kN, 5 kgf; torque 1 lbf-in, 2 lbf-ft,
3 N-m, 4 N-mm, 5 kgf-cm, 6 kN-m), ``comrdtrate`` RDT output rate (Hz), ``comrdtbsiz`` buffered-mode
records per datagram, ``setuserfilter`` filter index, ``cfgmr`` the transducer's rating per axis
(Fx;Fy;Fz;Tx;Ty;Tz in the force/torque units; 0: not given), ``runrate`` internal rate (Hz),
``runstat`` status word (hex), ``prodname``, ``setserial``.

Scaling: force (N) = counts / cfgcpf × (N per force unit); torque (N·m) = counts / cfgcpt × (N·m per
torque unit). An unknown unit, a missing or non-positive count factor is an error: a wrong scale
would silently corrupt every force.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

FORCE_UNITS = {"lbf": 1, "N": 2, "klbf": 3, "kN": 4, "kgf": 5}
TORQUE_UNITS = {"lbf-in": 1, "lbf-ft": 2, "N-m": 3, "N-mm": 4, "kgf-cm": 5, "kN-m": 6}
FORCE_TO_N = {"lbf": 4.4482216152605, "N": 1.0, "klbf": 4448.2216152605, "kN": 1000.0,
              "kgf": 9.80665}
"""N per force unit."""
TORQUE_TO_NM = {"lbf-in": 0.1129848290276167, "lbf-ft": 1.3558179483314004, "N-m": 1.0,
                "N-mm": 0.001, "kgf-cm": 0.0980665, "kN-m": 1000.0}
"""N·m per torque unit."""
_TORQUE_ALIASES = {"nm": "N-m", "n-m": "N-m", "nmm": "N-mm", "n-mm": "N-mm", "knm": "kN-m",
                   "kn-m": "kN-m", "lbfin": "lbf-in", "lbf-in": "lbf-in", "lbfft": "lbf-ft",
                   "lbf-ft": "lbf-ft", "kgfcm": "kgf-cm", "kgf-cm": "kgf-cm"}
_FORCE_ALIASES = {k.lower(): k for k in FORCE_UNITS}
FILTER_CUTOFF_HZ: dict[int, float | None] = {
    0: None, 1: 838.0, 2: 326.0, 3: 152.0, 4: 73.0, 5: 35.0, 6: 18.0, 7: 8.0,
}
"""Low-pass filter index (``setuserfilter``) → cutoff, Hz (None: no filter). Unsure: see
docs/protocols.md; the manual's table, not confirmed on a box."""
MAX_PAGE_BYTES = 256 * 1024
"""A real page is a few kB; anything this large is not a Net F/T page."""


class NetFtConfigError(ValueError):
    """netftapi2.xml is missing, unreadable or lacks a needed field."""


def force_unit(text: str) -> str:
    """Canonical force unit (``N``, ``lbf``, ...) of a unit string; NetFtConfigError if unknown."""
    unit = _FORCE_ALIASES.get(text.strip().lower())
    if unit is None:
        raise NetFtConfigError(f"unknown force unit {text!r}; expected one of {list(FORCE_UNITS)}")
    return unit


def torque_unit(text: str) -> str:
    """Canonical torque unit (``N-m``, ``lbf-in``, ...); NetFtConfigError if unknown."""
    unit = _TORQUE_ALIASES.get(text.strip().lower().replace("·", "-").replace(" ", ""))
    if unit is None:
        raise NetFtConfigError(
            f"unknown torque unit {text!r}; expected one of {list(TORQUE_UNITS)}"
        )
    return unit


@dataclass(frozen=True, slots=True)
class NetFtCalibration:
    """The box's scaling and stream settings.

    ``counts_per_force``: counts per ``force_unit``; ``counts_per_torque``: counts per
    ``torque_unit``; ``rdt_rate_hz``: RDT output rate, Hz; ``buffer_size``: records per buffered
    datagram; ``filter_index``: low-pass filter index (0 none); ``max_rating``: ``cfgmr``, the
    rating of Fx, Fy, Fz (force unit) and Tx, Ty, Tz (torque unit), 0 where not given (empty: the
    page has none).
    """

    counts_per_force: float
    counts_per_torque: float
    force_unit: str = "N"
    torque_unit: str = "N-m"
    rdt_rate_hz: int = 1000
    buffer_size: int = 40
    filter_index: int = 0
    product: str = "Net F/T"
    serial: str = ""
    max_rating: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        for name in ("counts_per_force", "counts_per_torque"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise NetFtConfigError(f"{name} must be a positive number, got {v!r}")
        force_unit(self.force_unit)
        torque_unit(self.torque_unit)
        if self.max_rating and (len(self.max_rating) != 6 or not all(
                math.isfinite(v) and v >= 0 for v in self.max_rating)):
            raise NetFtConfigError(f"max_rating must be 6 numbers >= 0, got {self.max_rating!r}")

    def force_scale_n(self) -> float:
        """N per count."""
        return FORCE_TO_N[force_unit(self.force_unit)] / self.counts_per_force

    def torque_scale_nm(self) -> float:
        """N·m per count."""
        return TORQUE_TO_NM[torque_unit(self.torque_unit)] / self.counts_per_torque

    def rating_n(self) -> tuple[float | None, ...]:
        """The rating per axis in N (Fx, Fy, Fz) and N·m (Tx, Ty, Tz); None where not given."""
        if not self.max_rating:
            return (None,) * 6
        f, t = FORCE_TO_N[force_unit(self.force_unit)], TORQUE_TO_NM[torque_unit(self.torque_unit)]
        return tuple((v * (f if i < 3 else t)) if v > 0 else None
                     for i, v in enumerate(self.max_rating))

    def filter_cutoff_hz(self) -> float | None:
        """Cutoff of the box's low-pass filter (None: none, or an index the table lacks)."""
        return FILTER_CUTOFF_HZ.get(self.filter_index)


def render_netftapi2(cal: NetFtCalibration, *, status: int = 0) -> str:
    """The page as the box serves it (one element per setting under ``<netft>``)."""
    fu, tu = force_unit(cal.force_unit), torque_unit(cal.torque_unit)
    fields = {
        "prodname": cal.product,
        "setserial": cal.serial or "FT00000",
        "runstat": f"0x{status:08X}",
        "runrate": "7000",
        "cfgcpf": f"{cal.counts_per_force:g}",
        "cfgcpt": f"{cal.counts_per_torque:g}",
        "cfgfu": str(FORCE_UNITS[fu]),
        "cfgtu": str(TORQUE_UNITS[tu]),
        "scfgfu": fu,
        "scfgtu": tu,
        "comrdtrate": str(cal.rdt_rate_hz),
        "comrdtbsiz": str(cal.buffer_size),
        "setuserfilter": str(cal.filter_index),
    }
    if cal.max_rating:
        fields["cfgmr"] = ";".join(f"{v:g}" for v in cal.max_rating)
    body = "".join(f"<{k}>{_escape(v)}</{k}>" for k, v in fields.items())
    return f'<?xml version="1.0" encoding="utf-8"?>\n<netft>{body}</netft>\n'


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def _code_unit(code: str | None, table: dict[str, int]) -> str | None:
    if code is None:
        return None
    for unit, number in table.items():
        if code.strip() == str(number):
            return unit
    return None


def parse_netftapi2(text: str | bytes) -> NetFtCalibration:
    """Parse the page; raise :class:`NetFtConfigError` (never anything else) when it is unusable.

    Units come from ``scfgfu``/``scfgtu`` (strings), else from the codes ``cfgfu``/``cfgtu``;
    a page with neither is taken as N and N·m (the factory setting), a unit that is present but
    unknown is an error.
    """
    if len(text) > MAX_PAGE_BYTES:
        raise NetFtConfigError(f"netftapi2.xml of {len(text)} bytes is too large")
    try:
        root = ET.fromstring(text)  # noqa: S314 - a device on the cell network, size-capped
    except (ET.ParseError, ValueError, TypeError, UnicodeError) as err:
        raise NetFtConfigError(f"netftapi2.xml is not XML: {err}") from None

    def get(tag: str) -> str | None:
        el = root.find(tag)
        return el.text.strip() if el is not None and el.text and el.text.strip() else None

    cpf, cpt = get("cfgcpf"), get("cfgcpt")
    if cpf is None or cpt is None:
        raise NetFtConfigError("netftapi2.xml lacks cfgcpf/cfgcpt (counts per force/torque)")
    fu_text = get("scfgfu") or _code_unit(get("cfgfu"), FORCE_UNITS)
    tu_text = get("scfgtu") or _code_unit(get("cfgtu"), TORQUE_UNITS)
    if fu_text is None and get("cfgfu") is not None:
        raise NetFtConfigError(f"netftapi2.xml has an unknown force unit code {get('cfgfu')!r}")
    if tu_text is None and get("cfgtu") is not None:
        raise NetFtConfigError(f"netftapi2.xml has an unknown torque unit code {get('cfgtu')!r}")
    try:
        rate = int(get("comrdtrate") or 1000)
        bsiz = int(get("comrdtbsiz") or 40)
        filt = int(get("setuserfilter") or 0)
        mr = get("cfgmr")
        rating = tuple(float(v) for v in mr.replace(",", ";").split(";")) if mr else ()
        cal = NetFtCalibration(
            counts_per_force=float(cpf),
            counts_per_torque=float(cpt),
            force_unit=force_unit(fu_text or "N"),
            torque_unit=torque_unit(tu_text or "N-m"),
            rdt_rate_hz=rate,
            buffer_size=bsiz,
            filter_index=filt,
            product=get("prodname") or "Net F/T",
            serial=get("setserial") or "",
            max_rating=rating,
        )
    except NetFtConfigError:
        raise
    except (ValueError, OverflowError) as err:
        raise NetFtConfigError(f"netftapi2.xml has a non-numeric field: {err}") from None
    if not 1 <= cal.rdt_rate_hz <= 7000:
        raise NetFtConfigError(f"netftapi2.xml comrdtrate {cal.rdt_rate_hz} outside 1..7000 Hz")
    if not 1 <= cal.buffer_size <= 100:
        raise NetFtConfigError(f"netftapi2.xml comrdtbsiz {cal.buffer_size} outside 1..100")
    return cal
