"""The reader's counting rules without files: sequence loss per source, the timestamp guard,
chunked STATUSTEXT; and a timestamp cut in half at the end of a file."""

from __future__ import annotations

from pathlib import Path

from smclog_helpers import known_history

from smc_offboard.logs.reader import (
    _REANCHOR_AFTER,
    MAX_JUMP_S,
    SourceStats,
    _Clock,
    read_tlog,
)
from smc_offboard.logs.synthetic import write_flight
from smc_offboard.wire import link


def _stats(seqs: list[int]) -> SourceStats:
    s = SourceStats()
    for q in seqs:
        s.add(q)
    return s


def test_sequence_gaps_count_as_lost_across_the_wrap() -> None:
    s = _stats([250, 251, 254, 255, 0, 3])
    assert (s.received, s.lost) == (6, 2 + 2)


def test_interleaved_counters_and_duplicates_are_not_loss() -> None:
    # two links of one sender (as QGroundControl logs its own messages), and a repeat
    s = _stats([10, 200, 11, 201, 12, 202, 12, 13, 203])
    assert s.lost == 0 and s.received == 9


def test_a_long_dropout_is_counted_up_to_half_the_sequence_ring() -> None:
    assert _stats([0, 100]).lost == 99


def test_clock_replaces_corrupted_timestamps_and_follows_a_real_gap() -> None:
    clock = _Clock([1000.0, 1000.1, 1e13, 1000.2])
    assert clock.last == 1000.0
    assert [clock(t) for t in (1000.3, 5e12, 1000.4, 10.0, 1000.35)] == [
        1000.3, 1000.3, 1000.4, 1000.4, 1000.4]
    assert clock.rejected == 2
    later = 1000.4 + 2 * MAX_JUMP_S
    got = [clock(later + i) for i in range(_REANCHOR_AFTER + 1)]
    assert got[-2] == later + _REANCHOR_AFTER - 1 and got[-1] == later + _REANCHOR_AFTER


def test_chunked_statustext_is_joined(tmp_path: Path) -> None:
    text = "SMC start scenario=a-long-scenario-name controller=sosmc_hga output=rates rate_hz=50"
    w = link.TlogWriter(tmp_path / "t.tlog")
    m = link.packer(1, 191)
    for i, msg in enumerate(link.statustext_chunks(m, 6, text)):
        w.write(link.pack(m, msg), 1.7e9 + i)
    w.close()
    (s,) = read_tlog(tmp_path / "t.tlog").statustexts
    assert s.text == text and (s.sysid, s.compid, s.t) == (1, 191, 0.0) and not s.maybe_cut


def test_a_timestamp_cut_at_the_end_is_a_truncation(tmp_path: Path) -> None:
    path = tmp_path / "f.tlog"
    write_flight(path, known_history())
    path.write_bytes(path.read_bytes() + b"\x00\x05\x12")
    raw = read_tlog(path)
    assert raw.stopped is not None and raw.stopped.startswith("truncated")
    assert raw.counts["DEBUG_FLOAT_ARRAY"] == 1001
