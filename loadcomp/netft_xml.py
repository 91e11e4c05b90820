"""The Net F/T box's ``/netftapi2.xml`` configuration page: render (simulator) and parse (ingest).

Fields used: ``cfgcpf``/``cfgcpt`` counts per force/torque unit, ``scfgfu``/``scfgtu`` unit strings,
``cfgfu``/``cfgtu`` unit codes (force 1 lbf, 2 N, 3 klbf, 4 kN, 5 kgf; torque 1 lbf-in, 2 lbf-ft,
3 N·m, 4 N·mm, 5 kgf·cm, 6 kN·m), ``comrdtrate`` RDT output rate (Hz), ``setuserfilter`` filter index.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

FORCE_UNITS = {"lbf": 1, "N": 2, "klbf": 3, "kN": 4, "kgf": 5}
TORQUE_UNITS = {"lbf-in": 1, "lbf-ft": 2, "Nm": 3, "Nmm": 4, "kgf-cm": 5, "kNm": 6}
# factor to N and N·m
FORCE_TO_N = {"lbf": 4.4482216152605, "N": 1.0, "klbf": 4448.2216152605, "kN": 1000.0, "kgf": 9.80665}
TORQUE_TO_NM = {"lbf-in": 0.112984829, "lbf-ft": 1.3558179483, "Nm": 1.0, "Nmm": 0.001,
                "kgf-cm": 0.0980665, "kNm": 1000.0}


class NetFtConfigError(ValueError):
    """netftapi2.xml is missing or lacks a needed field."""


@dataclass(frozen=True, slots=True)
class NetFtCalibration:
    counts_per_force: float
    counts_per_torque: float
    force_unit: str = "N"
    torque_unit: str = "Nm"
    rdt_rate_hz: int = 1000
    filter_index: int = 0
    product: str = "Net F/T"

    def force_scale_n(self) -> float:
        """N per count."""
        return FORCE_TO_N.get(self.force_unit, 1.0) / self.counts_per_force

    def torque_scale_nm(self) -> float:
        return TORQUE_TO_NM.get(self.torque_unit, 1.0) / self.counts_per_torque


def render_netftapi2(cal: NetFtCalibration, *, serial: str = "FT00000") -> str:
    fields = {
        "prodname": cal.product,
        "setserial": serial,
        "cfgcpf": f"{cal.counts_per_force:g}",
        "cfgcpt": f"{cal.counts_per_torque:g}",
        "cfgfu": str(FORCE_UNITS.get(cal.force_unit, 2)),
        "cfgtu": str(TORQUE_UNITS.get(cal.torque_unit, 3)),
        "scfgfu": cal.force_unit,
        "scfgtu": cal.torque_unit,
        "comrdtrate": str(cal.rdt_rate_hz),
        "comrdtbsiz": "40",
        "setuserfilter": str(cal.filter_index),
        "runrate": "7000",
        "runstat": "0x00000000",
    }
    body = "".join(f"<{k}>{v}</{k}>" for k, v in fields.items())
    return f'<?xml version="1.0" encoding="utf-8"?>\n<netft>{body}</netft>\n'


def parse_netftapi2(text: str) -> NetFtCalibration:
    try:
        root = ET.fromstring(text)  # noqa: S314 - a trusted device on the cell network
    except ET.ParseError as err:
        raise NetFtConfigError(f"netftapi2.xml is not XML: {err}") from None

    def get(tag: str) -> str | None:
        el = root.find(tag)
        return el.text.strip() if el is not None and el.text else None

    cpf, cpt = get("cfgcpf"), get("cfgcpt")
    if cpf is None or cpt is None:
        raise NetFtConfigError("netftapi2.xml lacks cfgcpf/cfgcpt (counts per force/torque)")
    try:
        return NetFtCalibration(
            counts_per_force=float(cpf),
            counts_per_torque=float(cpt),
            force_unit=get("scfgfu") or "N",
            torque_unit=get("scfgtu") or "Nm",
            rdt_rate_hz=int(get("comrdtrate") or 1000),
            filter_index=int(get("setuserfilter") or 0),
            product=get("prodname") or "Net F/T",
        )
    except ValueError as err:
        raise NetFtConfigError(f"netftapi2.xml has a non-numeric field: {err}") from None
