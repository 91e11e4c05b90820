"""RWS parsers: RAPID literals, JSON responses and the digest header, fed random input."""

from __future__ import annotations

import json
import math
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from requests.auth import HTTPDigestAuth

from loadcomp.protocols.rws_client import (
    RwsError,
    parse_rapid_bool,
    parse_rapid_int,
    parse_rapid_num,
    parse_rapid_string,
    states_of,
    status_message,
    symbol_value,
)
from loadcomp.protocols.rws_server import digest_response, parse_digest_header
from loadcomp.protocols.supervision import parse_state_word

PARSERS = (parse_rapid_bool, parse_rapid_num, parse_rapid_int, parse_rapid_string,
           parse_state_word)


@settings(max_examples=500, deadline=None)
@given(text=st.one_of(st.text(max_size=40), st.from_regex(r"\s*[-+]?\d*\.?\d*([eE][-+]?\d+)?\s*")))
def test_random_literals_parse_or_raise_rws_error(text: str) -> None:
    for parse in PARSERS:
        try:
            value: Any = parse(text)
        except RwsError:
            continue
        if isinstance(value, float):
            assert math.isfinite(value)


@settings(max_examples=200, deadline=None)
@given(x=st.floats(-1e30, 1e30, allow_nan=False))
def test_num_literals_as_rapid_prints_them(x: float) -> None:
    assert parse_rapid_num(f"{x:g}") == float(f"{x:g}")
    assert parse_rapid_num(repr(x)) == x


def test_literal_examples() -> None:
    assert parse_rapid_bool(" true ") is True and parse_rapid_bool("FALSE") is False
    assert parse_rapid_int("60") == 60 and parse_rapid_int("-1") == -1
    assert parse_rapid_string('"a ""q"" \\\\ \\41"') == 'a "q" \\ A'
    for bad in ("inf", "nan", "1_000", "0x10", "", "1e999"):
        with pytest.raises(RwsError):
            parse_rapid_num(bad)
    with pytest.raises(RwsError):
        parse_rapid_int("1.5")
    with pytest.raises(RwsError):
        parse_rapid_string('"unterminated')


json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=10),
    lambda kids: st.lists(kids, max_size=4) | st.dictionaries(
        st.sampled_from(["_embedded", "_state", "state", "value", "status", "msg", "x"]), kids,
        max_size=4),
    max_leaves=20,
)


@settings(max_examples=500, deadline=None)
@given(doc=json_values)
def test_random_json_responses_raise_only_rws_error(doc: object) -> None:
    for version in (1, 2):
        try:
            value = symbol_value(doc, version)
        except RwsError:
            pass
        else:
            assert isinstance(value, str)
    assert isinstance(status_message(doc), str)


def test_response_shapes_of_both_versions() -> None:
    v1 = {"_links": {}, "_embedded": {"_state": [{"_type": "rap-data", "value": "TRUE"}]}}
    v2 = {"_links": {}, "state": [{"_type": "rap-data", "value": "50"}]}
    assert symbol_value(v1, 1) == "TRUE" and symbol_value(v2, 2) == "50"
    with pytest.raises(RwsError):
        states_of(v1, 2)
    assert status_message({"_embedded": {"status": {"code": 400, "msg": "no symbol"}}}) == (
        "no symbol")
    assert status_message(json.loads("[1, 2]")) == ""


@settings(max_examples=500, deadline=None)
@given(text=st.one_of(st.text(max_size=120), st.text(max_size=120).map(lambda t: "Digest " + t)))
def test_random_digest_headers_give_a_dict(text: str) -> None:
    d = parse_digest_header(text)
    assert isinstance(d, dict) and all(isinstance(k, str) and k for k in d)


def test_digest_header_of_requests_is_parsed_and_verified() -> None:
    auth = HTTPDigestAuth("Default User", "robotics")
    auth.init_per_thread_state()
    challenge = {"realm": "validusers@robapi.abb", "nonce": "abc123", "qop": "auth",
                 "algorithm": "MD5", "opaque": "xyz"}
    auth._thread_local.chal = challenge  # type: ignore[attr-defined]
    header = auth.build_digest_header("GET", "http://127.0.0.1/rw/panel/ctrlstate?json=1")
    assert header is not None
    d = parse_digest_header(header)
    assert d["username"] == "Default User" and d["uri"] == "/rw/panel/ctrlstate?json=1"
    assert d["nonce"] == "abc123" and d["qop"] == "auth" and d["nc"] == "00000001"
    assert digest_response("Default User", "robotics", "GET", d["uri"], d) == d["response"]
    assert digest_response("Default User", "wrong", "GET", d["uri"], d) != d["response"]
