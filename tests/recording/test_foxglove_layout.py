"""The Foxglove layout in the repository and the schemas every channel carries.

Every message path of the layout must point at a topic loadcomp publishes and at a numeric field
of that topic's message type; the committed file is what ``python -m
loadcomp.recording.foxglove_layout`` writes.
"""

from __future__ import annotations

import json
import re
from typing import Any

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.descriptor import FieldDescriptor

from loadcomp.processing.estimators import ESTIMATORS
from loadcomp.recording.foxglove_layout import (
    DEVIATION_TOPIC,
    LAYOUT_ESTIMATORS,
    LAYOUT_PATH,
    layout_json,
)
from loadcomp.recording.mcapio import file_descriptor_set
from loadcomp.runtime.config import SERVICE_NAMES
from loadcomp.runtime.topics import _TYPES, message_class
from tests.helpers import ROOT

NUMERIC = {FieldDescriptor.TYPE_DOUBLE, FieldDescriptor.TYPE_FLOAT, FieldDescriptor.TYPE_INT32,
           FieldDescriptor.TYPE_INT64, FieldDescriptor.TYPE_UINT32, FieldDescriptor.TYPE_UINT64}
PATH = re.compile(r'^"(?P<topic>[^"]+)"\.(?P<field>\w+)$')


def _doc() -> dict[str, Any]:
    return json.loads(LAYOUT_PATH.read_text())


def test_the_committed_layout_is_the_generated_one() -> None:
    assert LAYOUT_PATH.read_text() == layout_json(), (
        "regenerate: python -m loadcomp.recording.foxglove_layout")
    assert "foxglove/loadcomp-layout.json" in (ROOT / "README.md").read_text()


def test_every_plotted_path_is_a_numeric_field_of_a_published_topic() -> None:
    doc = _doc()
    plots = {k: v for k, v in doc["configById"].items() if k.startswith("Plot!")}
    assert {"Plot!egm_z", "Plot!acceleration", "Plot!force", "Plot!peaks",
            "Plot!peak_deviation"} <= set(plots)
    checked = 0
    for pid, cfg in plots.items():
        for series in cfg["paths"]:
            value = series["value"]
            if value.startswith(DEVIATION_TOPIC):  # the user script's output
                assert re.fullmatch(
                    re.escape(DEVIATION_TOPIC) + r'\{estimator=="\w+"\}\.(raw_)?deviation_n', value
                ), value
                continue
            m = PATH.match(value)
            assert m, (pid, value)
            cls = message_class(m["topic"])
            assert cls is not None, (pid, value)
            field = cls.DESCRIPTOR.fields_by_name.get(m["field"])
            assert field is not None and field.type in NUMERIC, (pid, value)
            checked += 1
    assert checked >= 3 + 2 * len(LAYOUT_ESTIMATORS)
    assert set(LAYOUT_ESTIMATORS) <= set(ESTIMATORS)
    assert all(ESTIMATORS[e].causal for e in LAYOUT_ESTIMATORS)  # they run live


def test_log_panels_and_the_deviation_script() -> None:
    doc = _doc()
    logs = {v["topicToRender"] for k, v in doc["configById"].items() if k.startswith("RosOut!")}
    assert logs == {f"cell1/log/{s}" for s in SERVICE_NAMES}
    assert all(message_class(t).DESCRIPTOR.full_name == "foxglove.Log" for t in logs)  # type: ignore[union-attr]
    tabs = doc["configById"]["Tab!logs"]["tabs"]
    assert [t["layout"] for t in tabs] == [f"RosOut!log_{s}" for s in SERVICE_NAMES]
    script = doc["userNodes"]["peak_deviation"]["sourceCode"]
    for e in LAYOUT_ESTIMATORS:
        assert f'"cell1/peak/{e}"' in script
    peak = message_class("cell1/peak/diff")
    assert peak is not None
    for field in re.findall(r"m\.(\w+)", script):
        assert field in peak.DESCRIPTOR.fields_by_name, field
    # every panel id in the layout tree is configured
    ids: list[str] = []

    def walk(node: Any) -> None:
        if isinstance(node, str):
            ids.append(node)
        else:
            walk(node["first"])
            walk(node["second"])

    walk(doc["layout"])
    assert set(ids) <= set(doc["configById"]) and "Tab!logs" in ids


def test_every_schema_is_a_complete_file_descriptor_set() -> None:
    """A fresh descriptor pool built from the schema bytes alone resolves every message type."""
    for rel, cls in _TYPES.items():
        fds = descriptor_pb2.FileDescriptorSet.FromString(file_descriptor_set(cls.DESCRIPTOR))
        pool = descriptor_pool.DescriptorPool()
        for fd in fds.file:  # dependencies come first
            pool.Add(fd)
        fresh = message_factory.GetMessageClass(pool.FindMessageTypeByName(
            cls.DESCRIPTOR.full_name))
        sample = cls()
        assert fresh.FromString(sample.SerializeToString()) is not None, rel
