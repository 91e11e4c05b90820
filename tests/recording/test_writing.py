"""A recording written in a second process: the same bytes as in one, its errors raised here."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from loadcomp.recording.mcapio import RecordingWriter
from loadcomp.recording.writing import WriterProcess
from tests.recording.conftest import synthetic_messages


def _write(w: RecordingWriter | WriterProcess, msgs: list, per_call: int) -> None:
    w.metadata("pipeline", {"config_json": "{}"})
    topics = sorted({t for t, _, _ in msgs})
    for a in range(0, len(msgs), per_call):
        part = msgs[a:a + per_call]
        w.write_many(topics, [topics.index(t) for t, _, _ in part], [lt for _, _, lt in part],
                     (m.SerializeToString() for _, m, _ in part))
    w.metadata("replay", {"json": "{}"})


def test_the_same_calls_give_the_same_bytes_as_in_one_process(tmp_path: Path) -> None:
    msgs = synthetic_messages(3.0)
    one, two = tmp_path / "one.mcap", tmp_path / "two.mcap"
    with RecordingWriter(one) as w1:
        _write(w1, msgs, 700)
    with WriterProcess(two) as w2:
        _write(w2, msgs, 700)
        assert w2.messages == len(msgs)
    assert one.read_bytes() == two.read_bytes() and len(msgs) > 3000


def test_the_writing_process_error_is_raised_here_and_nothing_hangs(tmp_path: Path) -> None:
    w = WriterProcess(tmp_path / "no" / "such" / "dir" / "x.mcap")
    with pytest.raises(FileNotFoundError):
        for _ in range(200):  # it stopped at once: a call or the finish says why
            _write(w, synthetic_messages(0.2), 100)
        w.finish()
    with pytest.raises(OSError, match="closed"):
        w.metadata("late", {})
    out = tmp_path / "left.mcap"
    with pytest.raises(RuntimeError, match="mid-way"):
        with WriterProcess(out) as w3:
            _write(w3, synthetic_messages(0.5), 100)
            raise RuntimeError("mid-way")
    assert out.exists()  # abandoned, not finished: what reached the disk stays recoverable


def test_the_writing_process_imports_the_writer_and_the_message_types_only() -> None:
    """It starts while the replay (or the simulation) sets up: no estimators, no configuration,
    no bus, not even numpy until a window comes to be encoded there."""
    code = ("import sys, loadcomp.recording.writing, loadcomp.recording.mcapio; "
            "print(' '.join(sorted({m.split('.')[0] for m in sys.modules "
            "if m.split('.')[0] in ('numpy', 'scipy', 'pydantic', 'zenoh', 'yaml', 'filterpy')} "
            "| {m for m in sys.modules if m.startswith(('loadcomp.processing.estimat', "
            "'loadcomp.runtime.config'))})))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == []
