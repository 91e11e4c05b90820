"""ft/config: what the box says and the measured rate; at start, on change, once a second."""

from __future__ import annotations

import pytest

from loadcomp.protocols.ingest import RdtIngestCore
from loadcomp.protocols.netft_config import PAGE, ConfigAnnouncer, config_key, config_message
from loadcomp.protocols.netft_xml import NetFtCalibration
from loadcomp.protocols.rdt import pack_record

CAL = NetFtCalibration(100_000, 10_000, rdt_rate_hz=7000, buffer_size=7, filter_index=7,
                       max_rating=(3300.0,) * 3 + (300.0,) * 3, serial="FT1")


def test_the_message_says_what_the_box_says_and_what_the_stream_does() -> None:
    core = RdtIngestCore(CAL, buffered=True)
    core.restarted()
    for d in range(100):  # 7 records per datagram, ft_sequence +1 per record: 7 kHz
        raw = b"".join(pack_record(7 * d + i + 1, 7 * d + i, 0, (0, 0, 10, 0, 0, 0))
                       for i in range(7))
        core.on_datagram(raw, "127.0.0.1", d, d)
    m = config_message(core, source=PAGE, read_ns=123)
    assert (m.source, m.rdt_rate_hz, m.buffer_size, m.filter_index) == (PAGE, 7000, 7, 7)
    assert m.filter_cutoff_hz == 8.0 and m.mode == "buffered" and m.records_per_datagram == 7
    assert m.force_scale_n == 1e-5 and m.torque_scale_nm == 1e-4
    assert list(m.rating) == [3300.0] * 3 + [300.0] * 3
    assert list(m.limit) == pytest.approx([6600.0] * 3 + [600.0] * 3)
    assert m.measured_rate_hz == pytest.approx(7000.0) and not m.rate_mismatch
    assert (m.serial, m.session, m.source_time_ns) == ("FT1", 1, 123)


def test_announcer_publishes_at_start_on_change_and_once_a_second() -> None:
    core = RdtIngestCore(CAL, buffered=True)
    a = ConfigAnnouncer()
    s = 1_000_000_000
    assert a.next(config_key(core), 0) == 1  # at start
    assert a.next(config_key(core), s // 2) is None
    core.restarted()  # a new session is a change
    assert a.next(config_key(core), s // 2 + 1) == 2
    assert a.next(config_key(core), s) is None
    assert a.next(config_key(core), s // 2 + 1 + s) == 3  # once a second
    core.reconfigure(NetFtCalibration(100_000, 10_000, rdt_rate_hz=1000), buffered=False)
    assert a.next(config_key(core), s // 2 + 2 + s) == 4
