"""The ``.tlog``'s flush on a timer (``TlogWriter.flush_due``): the offboard's loop hands the
buffer to the kernel every ``TLOG_FLUSH_S``, not per iteration, and closing writes the rest."""

from __future__ import annotations

from pathlib import Path

from smc_offboard.wire import link

FRAME = bytes(range(40))


def _frames_on_disk(path: Path) -> int:
    return path.stat().st_size // (8 + len(FRAME))


def test_flush_due_writes_at_most_every_interval_and_close_writes_the_rest(tmp_path):
    """GIVEN a tlog flushed by flush_due WHEN frames are written between calls THEN they reach
    the file at the first call and then only once TLOG_FLUSH_S has passed; close writes the
    rest."""
    path = tmp_path / "f.tlog"
    w = link.TlogWriter(path)
    w.write_frame(FRAME)
    w.flush_due(100.0)
    assert _frames_on_disk(path) == 1
    w.write_frame(FRAME)
    w.flush_due(100.0 + 0.5 * link.TLOG_FLUSH_S)
    assert _frames_on_disk(path) == 1  # buffered: under 8 KB and within the interval
    w.flush_due(100.0 + link.TLOG_FLUSH_S)
    assert _frames_on_disk(path) == 2
    w.write_frame(FRAME)
    w.close()
    assert _frames_on_disk(path) == 3
    assert path.read_bytes()[-len(FRAME):] == FRAME
