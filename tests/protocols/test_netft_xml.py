"""netftapi2.xml: the page round-trips, and random or mutated pages fail only with a clear error."""

from __future__ import annotations

from dataclasses import replace

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from loadcomp.protocols.netft_xml import (
    FORCE_UNITS,
    TORQUE_UNITS,
    NetFtCalibration,
    NetFtConfigError,
    parse_netftapi2,
    render_netftapi2,
)


@settings(max_examples=100, deadline=None)
@given(cpf=st.floats(1, 1e9), cpt=st.floats(1, 1e9), fu=st.sampled_from(sorted(FORCE_UNITS)),
       tu=st.sampled_from(sorted(TORQUE_UNITS)), rate=st.integers(1, 7000))
def test_round_trip(cpf: float, cpt: float, fu: str, tu: str, rate: int) -> None:
    cal = NetFtCalibration(cpf, cpt, force_unit=fu, torque_unit=tu, rdt_rate_hz=rate)
    back = parse_netftapi2(render_netftapi2(cal))
    assert back.counts_per_force == pytest.approx(cpf, rel=1e-5)
    assert back.counts_per_torque == pytest.approx(cpt, rel=1e-5)
    assert (back.force_unit, back.torque_unit, back.rdt_rate_hz) == (fu, tu, rate)


def test_a_page_as_the_box_writes_it() -> None:
    page = ("<?xml version=\"1.0\"?><netft><prodname>Net F/T</prodname><runstat>0x00000000"
            "</runstat><cfgcpf>1000000</cfgcpf><cfgcpt>1000</cfgcpt><scfgfu>N</scfgfu>"
            "<scfgtu>Nm</scfgtu><comrdtrate>2000</comrdtrate><setuserfilter>3</setuserfilter>"
            "</netft>")
    cal = parse_netftapi2(page)
    assert cal.force_scale_n() == 1e-6 and cal.torque_scale_nm() == 1e-3
    assert (cal.torque_unit, cal.rdt_rate_hz, cal.filter_index) == ("N-m", 2000, 3)
    by_code = page.replace("<scfgfu>N</scfgfu><scfgtu>Nm</scfgtu>",
                           "<cfgfu>5</cfgfu><cfgtu>4</cfgtu>")
    cal = parse_netftapi2(by_code)
    assert (cal.force_unit, cal.torque_unit) == ("kgf", "N-mm")
    assert cal.force_scale_n() == pytest.approx(9.80665e-6)


def test_the_rating_filter_and_buffer_of_a_gamma_page() -> None:
    page = ("<netft><cfgcpf>1000000</cfgcpf><cfgcpt>1000000</cfgcpt><scfgfu>lbf</scfgfu>"
            "<scfgtu>Nm</scfgtu><cfgmr>330;330;990;30;30;0</cfgmr><comrdtbsiz>7</comrdtbsiz>"
            "<setuserfilter>7</setuserfilter></netft>")
    cal = parse_netftapi2(page)
    assert cal.max_rating == (330, 330, 990, 30, 30, 0) and cal.buffer_size == 7
    rating = cal.rating_n()
    assert rating[2] == pytest.approx(990 * 4.4482216152605) and rating[3] == 30
    assert rating[5] is None  # 0: not given
    assert cal.filter_cutoff_hz() == 8.0
    assert parse_netftapi2(render_netftapi2(cal)) == replace(cal, serial="FT00000")
    assert parse_netftapi2(render_netftapi2(NetFtCalibration(1, 1))).max_rating == ()


@pytest.mark.parametrize("page, reason", [
    ("", "not XML"),
    ("<netft><cfgcpf>1</cfgcpf></netft>", "lacks cfgcpf/cfgcpt"),
    ("<netft><cfgcpf>x</cfgcpf><cfgcpt>1</cfgcpt></netft>", "non-numeric"),
    ("<netft><cfgcpf>0</cfgcpf><cfgcpt>1</cfgcpt></netft>", "positive"),
    ("<netft><cfgcpf>nan</cfgcpf><cfgcpt>1</cfgcpt></netft>", "positive"),
    ("<netft><cfgcpf>1</cfgcpf><cfgcpt>1</cfgcpt><scfgfu>stone</scfgfu></netft>", "unknown force"),
    ("<netft><cfgcpf>1</cfgcpf><cfgcpt>1</cfgcpt><cfgtu>9</cfgtu></netft>", "unknown torque"),
    ("<netft><cfgcpf>1</cfgcpf><cfgcpt>1</cfgcpt><comrdtrate>0</comrdtrate></netft>", "1..7000"),
    ("<netft><cfgcpf>1</cfgcpf><cfgcpt>1</cfgcpt><comrdtbsiz>0</comrdtbsiz></netft>", "1..100"),
    ("<netft><cfgcpf>1</cfgcpf><cfgcpt>1</cfgcpt><cfgmr>1;2;3</cfgmr></netft>", "6 numbers"),
    ("<netft><cfgcpf>1</cfgcpf><cfgcpt>1</cfgcpt><cfgmr>1;2;3;4;5;-6</cfgmr></netft>",
     "6 numbers"),
    ("<netft><cfgcpf>1</cfgcpf><cfgcpt>1</cfgcpt><cfgmr>a;b</cfgmr></netft>", "non-numeric"),
])
def test_bad_pages_say_why(page: str, reason: str) -> None:
    with pytest.raises(NetFtConfigError, match=reason):
        parse_netftapi2(page)


@settings(max_examples=300, deadline=None)
@given(text=st.one_of(st.text(max_size=300), st.binary(max_size=300)))
def test_random_pages_raise_only_the_config_error(text: str | bytes) -> None:
    try:
        cal = parse_netftapi2(text)
    except NetFtConfigError:
        return
    assert cal.counts_per_force > 0 and cal.counts_per_torque > 0


VALID = render_netftapi2(NetFtCalibration(1e6, 1e6))


@settings(max_examples=300, deadline=None)
@given(cuts=st.lists(st.tuples(st.integers(0, len(VALID)), st.integers(0, 8), st.text(max_size=6)),
                     min_size=1, max_size=5))
def test_mutated_pages_raise_only_the_config_error(cuts: list[tuple[int, int, str]]) -> None:
    page = VALID
    for pos, n, insert in cuts:
        page = page[:pos] + insert + page[pos + n:]
    try:
        cal = parse_netftapi2(page)
    except NetFtConfigError:
        return
    assert cal.force_scale_n() > 0
