"""Foxglove: schemas for the WebSocket bridge and the repository's layout file.

- :func:`foxglove_schema`: a ``foxglove.Schema`` (protobuf, complete FileDescriptorSet) for a
  message class: the same bytes the recorder embeds in MCAP files, so the bridge and files agree.
- :func:`layout`: ``foxglove/loadcomp-layout.json`` (Foxglove's layout export format:
  ``configById``, ``layout``, ``userNodes``, …), regenerated with ``python -m
  loadcomp.recording.foxglove_layout``.
  Topics are the Zenoh keys (no leading slash), so message paths quote them:
  ``"cell1/robot/pose".z_mm``. Panels: EGM z (measured, planned, simulated truth); estimated
  acceleration per estimator (and the truth); raw vs compensated force per estimator (and the
  simulated contact force); peak per cycle (raw, compensated, reference) and the peak deviation
  per cycle (a user script computing ``peak_force_n − reference_force_n`` from
  ``cell1/peak/<estimator>``); the recorder's diag; one Log panel per service
  (``cell1/log/<service>``, ``foxglove.Log``).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import foxglove
from google.protobuf.message import Message

from loadcomp.recording.mcapio import file_descriptor_set
from loadcomp.runtime.config import SERVICE_NAMES

LAYOUT_PATH = Path(__file__).resolve().parents[2] / "foxglove" / "loadcomp-layout.json"
#: Estimators that run live (causal), plotted side by side; absent topics just stay empty.
LAYOUT_ESTIMATORS: tuple[str, ...] = (
    "diff", "ldd", "fcfe", "kf", "kf_ss", "savgol", "harmonic", "harmonic_kf",
)
DEVIATION_TOPIC = "/studio_script/peak_deviation"


def foxglove_schema(cls: type[Message]) -> foxglove.Schema:
    """The Foxglove SDK schema of a protobuf message class (name = full protobuf name)."""
    d = cls.DESCRIPTOR
    return foxglove.Schema(name=d.full_name, encoding="protobuf", data=file_descriptor_set(d))


def path(topic: str, field: str) -> str:
    """A Foxglove message path into a topic without leading slash: ``"cell1/x/y".field``."""
    return f'"{topic}".{field}'


def _series(value: str, label: str) -> dict[str, Any]:
    return {"value": value, "enabled": True, "timestampMethod": "receiveTime", "label": label}


def _plot(title: str, series: list[dict[str, Any]], y_label: str) -> dict[str, Any]:
    return {
        "paths": series,
        "foxglovePanelTitle": title,
        "xAxisVal": "timestamp",
        "isSynced": True,
        "showLegend": True,
        "legendDisplay": "top",
        "showXAxisLabels": True,
        "showYAxisLabels": True,
        "showPlotValuesInLegend": False,
        "yAxisLabel": y_label,
    }


def _split(direction: str, first: Any, second: Any, percent: float = 50) -> dict[str, Any]:
    return {"direction": direction, "first": first, "second": second, "splitPercentage": percent}


def _stack(direction: str, items: list[Any]) -> Any:
    """Nested splits giving each item an equal share."""
    if len(items) == 1:
        return items[0]
    return _split(direction, items[0], _stack(direction, items[1:]), 100 / len(items))


def _deviation_script(cell: str, estimators: tuple[str, ...]) -> str:
    inputs = ", ".join(json.dumps(f"{cell}/peak/{e}") for e in estimators)
    return f"""// Peak deviation per compression cycle: compensated and raw peak minus reference.
// Inputs: loadcomp.Peak on {cell}/peak/<estimator> (forces in N).
export const inputs = [{inputs}];
export const output = "{DEVIATION_TOPIC}";

type Output = {{
  estimator: string;
  cycle: number;
  deviation_n: number;
  raw_deviation_n: number;
  counted: boolean;
}};

export default function script(event: {{ topic: string; message: any }}): Output | undefined {{
  const m = event.message;
  if (m.reference_force_n === undefined || m.reference_force_n === null) {{
    return undefined;
  }}
  return {{
    estimator: m.estimator,
    cycle: m.cycle,
    deviation_n: m.peak_force_n - m.reference_force_n,
    raw_deviation_n: m.raw_peak_force_n - m.reference_force_n,
    counted: m.counted,
  }};
}}
"""


def layout(cell: str = "cell1", estimators: tuple[str, ...] = LAYOUT_ESTIMATORS,
           services: tuple[str, ...] = SERVICE_NAMES) -> dict[str, Any]:
    """The layout document (Foxglove's layout-file format)."""
    pose, truth = f"{cell}/robot/pose", f"{cell}/sim/truth"
    first = estimators[0]
    panels: dict[str, dict[str, Any]] = {
        "Plot!egm_z": _plot("EGM z", [
            _series(path(pose, "z_mm"), "EGM z (mm)"),
            _series(path(pose, "planned_z_mm"), "planned z (mm)"),
            _series(path(truth, "z_true_mm"), "true z, simulation (mm)"),
        ], "z (mm)"),
        "Plot!acceleration": _plot("Estimated acceleration per estimator", [
            *(_series(path(f"{cell}/estimate/{e}", "a_mm_s2"), f"{e} (mm/s²)") for e in estimators),
            _series(path(truth, "a_true_mm_s2"), "true, simulation (mm/s²)"),
        ], "a (mm/s²)"),
        "Plot!force": _plot("Force: raw vs compensated", [
            _series(path(f"{cell}/force/{first}", "fz_mes_n"), "raw (N)"),
            *(_series(path(f"{cell}/force/{e}", "fz_comp_n"), f"compensated, {e} (N)")
              for e in estimators),
            _series(path(truth, "contact_force_n"), "contact, simulation (N)"),
        ], "F (N)"),
        "Plot!peaks": _plot("Peak force per cycle", [
            _series(path(f"{cell}/peak/{first}", "raw_peak_force_n"), "raw peak (N)"),
            _series(path(f"{cell}/peak/{first}", "reference_force_n"), "reference (N)"),
            *(_series(path(f"{cell}/peak/{e}", "peak_force_n"), f"peak, {e} (N)")
              for e in estimators),
        ], "F (N)"),
        "Plot!peak_deviation": _plot("Peak deviation per cycle (peak − reference)", [
            _series(f'{DEVIATION_TOPIC}{{estimator=="{first}"}}.raw_deviation_n',
                    "raw (N)"),
            *(_series(f'{DEVIATION_TOPIC}{{estimator=="{e}"}}.deviation_n', f"{e} (N)")
              for e in estimators),
        ], "ΔF (N)"),
        "RawMessages!recorder_diag": {
            "topicPath": f'"{cell}/diag/recorder"',
            "diffEnabled": False,
            "diffMethod": "custom",
            "diffTopicPath": "",
            "showFullMessageForDiff": False,
            "foxglovePanelTitle": "recorder diag",
        },
    }
    tabs = []
    for svc in services:
        pid = f"RosOut!log_{svc}"
        panels[pid] = {
            "searchTerms": [],
            "minLogLevel": 1,
            "topicToRender": f"{cell}/log/{svc}",
            "foxglovePanelTitle": f"log: {svc}",
        }
        tabs.append({"title": svc, "layout": pid})
    panels["Tab!logs"] = {"activeTabIdx": 0, "tabs": tabs}
    left = _stack("column", ["Plot!egm_z", "Plot!acceleration", "Plot!force"])
    right = _stack("column", [
        "Plot!peaks", "Plot!peak_deviation", _split("row", "Tab!logs", "RawMessages!recorder_diag",
                                                     70),
    ])
    return {
        "configById": panels,
        "globalVariables": {},
        "userNodes": {
            "peak_deviation": {
                "name": "peak_deviation",
                "sourceCode": _deviation_script(cell, estimators),
            },
        },
        "playbackConfig": {"speed": 1},
        "layout": _split("row", left, right, 55),
    }


def layout_json(**kwargs: Any) -> str:
    return json.dumps(layout(**kwargs), indent=2, ensure_ascii=False) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Write the layout file (default: the repository's ``foxglove/loadcomp-layout.json``)."""
    args = sys.argv[1:] if argv is None else argv
    out = Path(args[0]) if args else LAYOUT_PATH
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(layout_json())
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
