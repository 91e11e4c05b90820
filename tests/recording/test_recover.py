"""``loadcomp recover``: every complete record of a cut or damaged file comes back, the loss is
reported, bad input is refused with a clear error and nothing is overwritten."""

from __future__ import annotations

from pathlib import Path

import pytest
from mcap.reader import make_reader

from loadcomp.recording.mcapio import file_info
from loadcomp.recording.recover import RecoverError, recover
from tests.helpers import loadcomp
from tests.mcap_check import decode_with_embedded_schemas
from tests.recording.conftest import write_synthetic


def _raw(path: Path) -> list[tuple[str, int, int, bytes]]:
    """(topic, log_time, sequence, payload) of every message, in file order."""
    with open(path, "rb") as f:
        return [(c.topic, m.log_time, m.sequence, m.data)
                for _s, c, m in make_reader(f).iter_messages(log_time_order=False)]


def _chunk_ends(path: Path) -> list[int]:
    """End offset of each chunk of a finished file, in file order."""
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    return sorted(c.chunk_start_offset + c.chunk_length for c in summary.chunk_indexes)


@pytest.fixture(scope="module")
def finished(tmp_path_factory: pytest.TempPathFactory) -> Path:
    p = tmp_path_factory.mktemp("recover") / "full.mcap"
    write_synthetic(p, 2.0, checkpoint_every=500)  # ~2.6k messages in 6 chunks
    return p


def test_a_finished_file_is_rewritten_whole(finished: Path, tmp_path: Path) -> None:
    r = recover(finished, tmp_path / "out.mcap")
    assert r.complete and not r.anything_lost
    assert _raw(tmp_path / "out.mcap") == _raw(finished)
    assert file_info(tmp_path / "out.mcap").metadata == ["pipeline"]
    assert "lost: nothing" in "\n".join(r.lines())


def test_every_cut_keeps_exactly_the_complete_chunks(finished: Path, tmp_path: Path) -> None:
    data = finished.read_bytes()
    original = _raw(finished)
    ends = _chunk_ends(finished)
    cuts = [ends[1] + 7, ends[2], ends[3] - 1, (ends[3] + ends[4]) // 2, len(data) - 20]
    for cut in cuts:
        src = tmp_path / f"cut{cut}.mcap"
        src.write_bytes(data[:cut])
        with pytest.raises(Exception):  # noqa: B017 - any reader error: the cut file is unreadable
            file_info(src)
        out = tmp_path / f"cut{cut}.recovered.mcap"
        r = recover(src, out)
        got = _raw(out)
        complete_chunks = sum(1 for e in ends if e <= cut)
        assert r.chunks == complete_chunks, cut
        assert got == original[: len(got)], "recovered messages are an exact prefix"
        assert r.messages == len(got) and sum(r.per_topic.values()) == len(got)
        if cut == len(data) - 20:  # cut in the summary: the data section is whole
            assert got == original and r.data_end and not r.anything_lost
            continue
        assert len(got) < len(original) and r.anything_lost
        text = "\n".join(r.lines())
        assert "lost:" in text
        if r.cut_record == "chunk":
            assert f"offset {r.good_until}" in text and "bytes short" in text
        # the output is a valid, finished file any reader opens, decodable from its own schemas
        assert file_info(out).messages == len(got)
        decoded = decode_with_embedded_schemas(out)
        assert sum(len(v) for v in decoded.values()) == len(got)


def test_a_corrupt_chunk_is_skipped_and_the_rest_kept(finished: Path, tmp_path: Path) -> None:
    data = bytearray(finished.read_bytes())
    with open(finished, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    bad = chunks[2]
    data[bad.chunk_start_offset + bad.chunk_length - 40] ^= 0xFF  # inside the compressed data
    src = tmp_path / "corrupt.mcap"
    src.write_bytes(bytes(data))
    r = recover(src, tmp_path / "corrupt.recovered.mcap")
    assert r.complete and r.chunks == len(chunks) - 1
    assert len(r.lost_chunks) == 1 and r.lost_chunks[0].offset == bad.chunk_start_offset
    assert r.lost_chunks[0].start_ns == bad.message_start_time
    original = _raw(finished)
    got = _raw(tmp_path / "corrupt.recovered.mcap")
    assert len(got) < len(original) and set(got) <= set(original)
    assert got[-1] == original[-1]  # the chunks after the damaged one are all there
    assert "lost: chunk at offset" in "\n".join(r.lines())


def test_bad_input_is_refused_and_nothing_is_overwritten(finished: Path, tmp_path: Path) -> None:
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    with pytest.raises(RecoverError, match="empty file"):
        recover(empty)
    text = tmp_path / "notes.mcap"
    text.write_text("not a recording\n")
    with pytest.raises(RecoverError, match="not an MCAP file"):
        recover(text)
    with pytest.raises(RecoverError, match="no such file|No such file"):
        recover(tmp_path / "missing.mcap")
    with pytest.raises(RecoverError, match="must not be the file"):
        recover(finished, finished)
    taken = tmp_path / "taken.mcap"
    taken.write_bytes(b"keep me")
    with pytest.raises(RecoverError, match="exists; pass --force"):
        recover(finished, taken)
    assert taken.read_bytes() == b"keep me"
    assert not list(tmp_path.glob("*.partial"))


def test_cli(finished: Path, tmp_path: Path) -> None:
    src = tmp_path / "killed.mcap"
    src.write_bytes(finished.read_bytes()[: finished.stat().st_size // 2])
    proc = loadcomp("recover", str(src), "--out", str(tmp_path / "ok.mcap"))
    assert "kept:" in proc.stdout and "lost:" in proc.stdout and "cell1/robot/pose" in proc.stdout
    bad = loadcomp("recover", str(tmp_path / "nothing.mcap"), check=False)
    assert bad.returncode == 1 and "nothing.mcap" in bad.stderr


def test_the_kept_counts_are_under_kept_not_under_lost(finished: Path, tmp_path: Path) -> None:
    src = tmp_path / "cut.mcap"
    src.write_bytes(finished.read_bytes()[: finished.stat().st_size // 2])
    lines = loadcomp("recover", str(src), "--out", str(tmp_path / "ok.mcap")).stdout.splitlines()
    kept = next(i for i, line in enumerate(lines) if line.startswith("kept:"))
    lost = next(i for i, line in enumerate(lines) if line.startswith("lost:"))
    report = recover(src, tmp_path / "again.mcap")
    per_topic = [f"  kept {t}: {n}" for t, n in sorted(report.per_topic.items())]
    assert lines[kept + 1: kept + 1 + len(per_topic)] == per_topic  # right under "kept:"
    assert kept + len(per_topic) < lost
    assert not any("cell1/" in line for line in lines[lost:])  # nothing kept after "lost"
