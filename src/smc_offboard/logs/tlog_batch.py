"""A clean ``.tlog`` read in batch: the same :class:`~smc_offboard.logs.reader.RawLog` as
:func:`~smc_offboard.logs.reader.read_tlog`, 6-8 times faster.

:func:`read_tlog` hands every message to pymavlink's parser and builds one Python object per
message (35 s for one hour at 100 Hz). Here one Python loop only walks the record headers
(8-byte timestamp, MAVLink 1 or 2 header, payload length); then, per message id, the payloads
are unpacked in one numpy pass with pymavlink's own definitions of each message (its struct
format, field order and CRC extra byte), the X.25 checksums are checked column-wise, and the
series are built with :mod:`smc_offboard.logs.frames_np`. The few messages that need objects
(HEARTBEAT, STATUSTEXT) are decoded by pymavlink itself.

Anything this path does not reproduce exactly makes it give up (``None``), and the scalar
reader reads the file: a byte that is not a MAVLink start where a record should begin, a bad
checksum, an unknown message id, a signed packet, a timestamp the clock guard would replace.
``tests/logs/test_tlog_batch.py`` pins the two readers to each other on the shared and
synthetic logs, truncated ones included.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from smc_offboard.logs import frames_np
from smc_offboard.logs.reader import (
    _ANCHOR_SAMPLES,
    DECODERS,
    MAX_BACKSTEP_S,
    MAX_JUMP_S,
    SERIES_COLUMNS,
    Heartbeat,
    RawLog,
    Series,
    SourceStats,
    _Clock,
    _StatusTexts,
)
from smc_offboard.wire import link
from smc_offboard.wire.log_schema import SMC_ARRAY_ID, SMC_ARRAY_NAME, SMC_FIELDS

V1, V2 = 0xFE, 0xFD
_TOKEN = re.compile(r"(\d*)([a-zA-Z?])")
_NP = {"b": "i1", "B": "u1", "h": "i2", "H": "u2", "i": "i4", "I": "u4", "q": "i8", "Q": "u8",
       "f": "f4", "d": "f8", "c": "S1"}
Progress = Callable[[int], None]


class GiveUp(Exception):
    """The file needs the scalar reader."""


def _walk(data: bytes, progress: Progress | None) -> tuple[np.ndarray, int | None]:
    """Start offsets of the complete records, and where an incomplete last one starts (the
    byte :func:`read_tlog` names) or None."""
    n = len(data)
    starts: list[int] = []
    append = starts.append
    off = 0
    k = 0
    while True:
        if off + 8 > n:  # a cut timestamp (or the end)
            return np.asarray(starts, dtype=np.int64), (off if off < n else None)
        if off + 8 == n:  # a timestamp with nothing after it: read_tlog says nothing
            return np.asarray(starts, dtype=np.int64), None
        magic = data[off + 8]
        if off + 10 > n:
            if magic in (V1, V2):
                return np.asarray(starts, dtype=np.int64), off + 8
            raise GiveUp("no MAVLink start")
        if magic == V2:
            if data[off + 10]:  # incompat flags: signed
                raise GiveUp("signed packet")
            size = 12 + data[off + 9]
        elif magic == V1:
            size = 8 + data[off + 9]
        else:
            raise GiveUp("no MAVLink start")
        if off + 8 + size > n:
            return np.asarray(starts, dtype=np.int64), off + 8
        append(off)
        off += 8 + size
        k += 1
        if progress is not None and not k & 0xFFFF:
            progress(off)


def _crc(rows: np.ndarray, extra: int) -> np.ndarray:
    """X.25 (CRC-16/MCRF4XX) of each row of bytes, then the CRC extra byte."""
    acc: np.ndarray = np.full(len(rows), 0xFFFF, dtype=np.uint32)
    cols = [rows[:, j].astype(np.uint32) for j in range(rows.shape[1])]
    cols.append(np.full(len(rows), extra, dtype=np.uint32))
    for b in cols:
        tmp = (b ^ (acc & 0xFF)) & 0xFF
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        acc = ((acc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF
    return acc


def _dtype(cls: Any) -> np.dtype:
    """The numpy record of a pymavlink message's wire payload (its ``unpacker`` format)."""
    tokens = _TOKEN.findall(cls.unpacker.format.lstrip("<"))
    fields: list[Any] = []
    i = 0
    for count, ch in tokens:
        c = int(count) if count else 1
        if ch == "s":
            fields.append((cls.ordered_fieldnames[i], f"S{c}"))
            i += 1
        else:  # '4f' is one array field (pymavlink's array_lengths)
            name = cls.ordered_fieldnames[i]
            length = cls.array_lengths[i]
            if length:
                fields.append((name, f"<{_NP[ch]}", (length,)))
                i += 1
                continue
            for _ in range(c):
                fields.append((cls.ordered_fieldnames[i], f"<{_NP[ch]}"))
                i += 1
    dt = np.dtype(fields)
    if dt.itemsize != cls.unpacker.size:
        raise GiveUp(f"layout of {cls.msgname}")
    return dt


class _Records:
    """The complete records of a file, with their header fields as arrays."""

    def __init__(self, data: bytes, starts: np.ndarray) -> None:
        self.data = data
        self.buf = np.frombuffer(data, dtype=np.uint8)
        self.starts = starts
        b = self.buf
        s = starts
        v2 = b[s + 8] == V2
        self.v2 = v2
        self.plen = b[s + 9].astype(np.int64)
        self.hdr = np.where(v2, 10, 6)
        h = s + 8
        self.seq = np.where(v2, b[h + 4], b[h + 2]).astype(np.int64)
        self.sysid = np.where(v2, b[h + 5], b[h + 3]).astype(np.int64)
        self.compid = np.where(v2, b[h + 6], b[h + 4]).astype(np.int64)
        idx2 = np.minimum(h + 9, len(b) - 1)
        self.msgid = np.where(v2, b[h + 7].astype(np.int64) | (b[h + 8].astype(np.int64) << 8)
                              | (b[idx2].astype(np.int64) << 16), b[h + 5].astype(np.int64))
        stamp = np.lib.stride_tricks.sliding_window_view(b, 8)[s]
        self.usec = np.ascontiguousarray(stamp).view(">u8").reshape(-1)

    def keep(self, mask: np.ndarray) -> None:
        for k in ("starts", "v2", "plen", "hdr", "seq", "sysid", "compid", "msgid", "usec"):
            setattr(self, k, getattr(self, k)[mask])

    def gather(self, first: np.ndarray, length: int) -> np.ndarray:
        """Rows of ``length`` bytes starting at each of ``first`` (rows of a sliding-window
        view: one copy per row, no index array per byte)."""
        if length == 0:
            return np.zeros((len(first), 0), dtype=np.uint8)
        return np.lib.stride_tricks.sliding_window_view(self.buf, length)[first]

    def payloads(self, idx: np.ndarray, size: int) -> np.ndarray:
        """Rows of ``size`` payload bytes (zero-padded like pymavlink) of records ``idx``."""
        out = np.zeros((len(idx), size), dtype=np.uint8)
        plen = self.plen[idx]
        for n in np.unique(plen).tolist():
            at = np.flatnonzero(plen == n)
            sel = idx[at]
            m = min(int(n), size)
            out[at, :m] = self.gather(self.starts[sel] + 8 + self.hdr[sel], m)
        return out

    def check_crc(self, idx: np.ndarray, extra: int) -> None:
        for plen in np.unique(self.plen[idx]).tolist():
            for v2 in (True, False):
                sel = idx[(self.plen[idx] == plen) & (self.v2[idx] == v2)]
                if not len(sel):
                    continue
                hdr = 10 if v2 else 6
                span = hdr - 1 + int(plen)  # after the magic, up to the checksum
                rows = self.gather(self.starts[sel] + 9, span + 2)
                got = rows[:, span].astype(np.uint32) | (rows[:, span + 1].astype(np.uint32)
                                                         << 8)
                if np.any(_crc(rows[:, :span], extra) != got):
                    raise GiveUp("bad checksum")

    def packet(self, i: int) -> bytearray:
        s = int(self.starts[i]) + 8
        return bytearray(self.data[s:s + int(self.hdr[i]) + int(self.plen[i]) + 2])


def _clock_times(usec: np.ndarray) -> np.ndarray:
    """:class:`_Clock` on every timestamp, or GiveUp where it would replace one."""
    t = usec * 1e-6
    clock = _Clock(t[:_ANCHOR_SAMPLES].tolist())
    last0 = clock.last
    if not math.isfinite(last0):
        raise GiveUp("no anchor")
    prev = np.concatenate([[last0], np.maximum.accumulate(np.maximum(t, last0))[:-1]])
    if np.any(t < prev - MAX_BACKSTEP_S) or np.any(t > prev + MAX_JUMP_S):
        raise GiveUp("implausible timestamps")
    return np.maximum(t, prev)


def _sources(raw: RawLog, rec: _Records) -> None:
    """:class:`SourceStats` per (sysid, compid), the runs of +1 sequence numbers in bulk."""
    key = rec.sysid * 256 + rec.compid
    for k in np.unique(key):
        seqs = rec.seq[key == k]
        stats = SourceStats()
        trivial = np.concatenate([[False], (np.diff(seqs) % 256) == 1])
        run = 0
        for j in np.flatnonzero(~trivial).tolist() + [len(seqs)]:
            # the trivial ones between the last add and j: received, counter moved on
            n_triv = j - run - 1 if j > 0 else 0
            if n_triv > 0:
                stats.received += n_triv
                stats.counters[0] = int(seqs[j - 1])
            if j < len(seqs):
                stats.add(int(seqs[j]))
            run = j
        raw.sources[(int(k) // 256, int(k) % 256)] = stats


def _f(a: np.ndarray) -> np.ndarray:
    return a.astype(float)


def _finite(*cols: np.ndarray) -> np.ndarray:
    return np.logical_and.reduce([np.isfinite(c) for c in cols])


def _series_rows(name: str, r: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]] | None:
    """(mask of the rows kept, [boot_s, columns...]) as :data:`reader.DECODERS` decodes
    ``name``."""
    nan = np.nan

    def masked(v: np.ndarray, ignored: np.ndarray) -> np.ndarray:
        v = _f(v)
        return np.where(ignored | ~np.isfinite(v), nan, v)

    def target() -> np.ndarray:
        return _f(r["target_system"]) * 256 + _f(r["target_component"])

    if name in ("ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED"):
        boot = _f(r["time_boot_ms"]) * 1e-3
        w = [_f(r[k]) for k in ("rollspeed", "pitchspeed", "yawspeed")] if name != (
            "LOCAL_POSITION_NED") else None
        if name == "ATTITUDE":
            e = [_f(r[k]) for k in ("roll", "pitch", "yaw")]
            ok = _finite(*e, *w)  # type: ignore[misc]
            cols = [*frames_np.euler_ned_to_enu(*e), *frames_np.frd_to_flu(*w)]  # type: ignore[misc]
        elif name == "ATTITUDE_QUATERNION":
            q = tuple(_f(r[f"q{i}"]) for i in range(1, 5))
            _, nonzero = frames_np.quat_normalise(q)  # type: ignore[arg-type]
            ok = _finite(*q, *w) & nonzero  # type: ignore[misc]
            cols = [*frames_np.euler_enu_from_quat_ned(q),  # type: ignore[arg-type]
                    *frames_np.frd_to_flu(*w)]  # type: ignore[misc]
        else:
            p = [_f(r[k]) for k in "xyz"]
            v = [_f(r[k]) for k in ("vx", "vy", "vz")]
            ok = _finite(*p, *v)
            cols = [*frames_np.ned_to_enu(*p), *frames_np.ned_to_enu(*v)]
        return ok, [boot, *cols]
    if name in ("POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_LOCAL_NED"):
        ok = r["coordinate_frame"] == link.MAV_FRAME_LOCAL_NED
        m = r["type_mask"].astype(np.int64)
        pos = [masked(r[k], (m & bit) != 0) for k, bit in (("x", 1), ("y", 2), ("z", 4))]
        vel = [masked(r[k], (m & bit) != 0) for k, bit in (("vx", 8), ("vy", 16), ("vz", 32))]
        yaw = masked(r["yaw"], (m & 1024) != 0)
        yaw_enu = np.where(np.isfinite(yaw), frames_np.wrap_pi(0.5 * np.pi - yaw), nan)
        head = [_f(r["time_boot_ms"]) * 1e-3]
        if name.startswith("SET_"):
            head.append(target())
        return ok, [*head, *frames_np.ned_to_enu(*pos), yaw_enu, *frames_np.ned_to_enu(*vel)]
    if name in ("ATTITUDE_TARGET", "SET_ATTITUDE_TARGET"):
        m = r["type_mask"].astype(np.int64)
        q = tuple(_f(r["q"][:, i]) for i in range(4))
        use_q = ((m & 128) == 0) & _finite(*q)
        euler = [np.where(use_q, c, nan)
                 for c in frames_np.euler_enu_from_quat_ned(q)]  # type: ignore[arg-type]
        w = [_f(r[k]) for k in ("body_roll_rate", "body_pitch_rate", "body_yaw_rate")]
        use_w = ((m & 7) == 0) & _finite(*w)
        w_flu = [np.where(use_w, c, nan) for c in frames_np.frd_to_flu(*w)]
        thrust = masked(r["thrust"], (m & 64) != 0)
        head = [_f(r["time_boot_ms"]) * 1e-3]
        if name.startswith("SET_"):
            head.append(target())
        return np.ones(len(r), bool), [*head, *euler, *w_flu, thrust]
    if name in ("ACTUATOR_CONTROL_TARGET", "SET_ACTUATOR_CONTROL_TARGET"):
        ok = r["group_mlx"] == 0
        c = r["controls"]
        head = [_f(r["time_usec"]) * 1e-6]
        if name.startswith("SET_"):
            head.append(target())
        return ok, [*head, *frames_np.frd_to_flu(_f(c[:, 0]), _f(c[:, 1]), _f(c[:, 2])),
                    _f(c[:, 3])]
    if name == "SERVO_OUTPUT_RAW":
        return r["port"] == 0, [_f(r["time_usec"]) * 1e-6, *(
            _f(r[f"servo{i}_raw"]) for i in range(1, link.SERVO_CHANNELS + 1))]
    if name == "DEBUG_FLOAT_ARRAY":
        ok = (r["array_id"] == SMC_ARRAY_ID) & (r["name"] == SMC_ARRAY_NAME.encode())
        d = r["data"]
        return ok, [_f(r["time_usec"]) * 1e-6, *(_f(d[:, i]) for i in range(len(SMC_FIELDS)))]
    if name == "TIMESYNC":
        return np.ones(len(r), bool), [np.full(len(r), nan), _f(r["tc1"]), _f(r["ts1"])]
    return None


def read_tlog_batch(path: str | Path, progress: Progress | None = None) -> RawLog | None:
    """The RawLog :func:`read_tlog` would return, or None where only it can read the file."""
    try:
        return _read(Path(path), progress)
    except GiveUp:
        return None


def _read(path: Path, progress: Progress | None) -> RawLog:
    data = path.read_bytes()
    raw = RawLog(path, len(data))
    starts, cut = _walk(data, progress)
    if not len(starts):
        raise GiveUp("no record")
    rec = _Records(data, starts)
    classes = link.mavlink.mavlink_map
    ids = np.unique(rec.msgid)
    unknown = [int(i) for i in ids if int(i) not in classes]
    if unknown:  # read_tlog counts them and skips them before the clock and the sources
        known = ~np.isin(rec.msgid, unknown)
        for i in unknown:
            raw.counts[f"UNKNOWN_{i}"] = int((rec.msgid == i).sum())
        raw.unknown = int((~known).sum())
        rec.keep(known)
    if not len(rec.starts):
        raise GiveUp("no known message")
    t_abs = _clock_times(rec.usec)
    raw.start_unix_s = float(t_abs[0])
    t = t_abs - t_abs[0]
    src = rec.sysid * 256 + rec.compid
    order = np.argsort(rec.msgid, kind="stable")
    bounds = np.flatnonzero(np.diff(rec.msgid[order])) + 1
    texts = _StatusTexts()
    hb_rows: list[tuple[int, Heartbeat]] = []
    series: dict[str, Series] = {}  # each kind comes from one message (reader.DECODERS)
    mav = link.packer()
    for idx in np.split(order, bounds):
        cls = classes[int(rec.msgid[idx[0]])]
        name = cls.msgname
        rec.check_crc(idx, cls.crc_extra)
        raw.counts[name] = len(idx)
        raw.msg_times[name] = t[idx]
        if name in ("HEARTBEAT", "STATUSTEXT"):
            for i in idx.tolist():
                msg = mav.decode(rec.packet(i))
                s = (int(rec.sysid[i]), int(rec.compid[i]))
                if name == "HEARTBEAT":
                    hb_rows.append((i, Heartbeat(float(t[i]), *s, msg.type, msg.autopilot,
                                                 msg.base_mode, msg.custom_mode,
                                                 msg.system_status)))
                else:
                    texts.add(float(t[i]), s, msg)
            continue
        dec = DECODERS.get(name)
        if dec is None:
            continue
        dt = _dtype(cls)
        rows = rec.payloads(idx, dt.itemsize)
        r = np.ascontiguousarray(rows).view(dt).reshape(-1)
        got = _series_rows(name, r)
        if got is None:
            raise GiveUp(f"no batch decoder for {name}")
        ok, cols = got
        sel = idx[ok]
        names = SERIES_COLUMNS[dec[0]]
        series[dec[0]] = Series(t[sel], src[sel], cols[0][ok],
                                {n: c[ok] for n, c in zip(names, cols[1:], strict=True)})
    raw.heartbeats = [h for _, h in sorted(hb_rows, key=lambda x: x[0])]
    raw.statustexts = texts.finish()
    _sources(raw, rec)
    empty = np.zeros(0)
    raw.series = {k: series.get(k) or Series(empty, empty.astype(int), empty,
                                              {c: empty for c in cols})
                  for k, cols in SERIES_COLUMNS.items()}
    raw.duration_s = float(t[-1])
    if cut is not None:
        raw.stopped = (f"truncated: an incomplete message at byte {cut:,} of {len(data):,}, "
                       f"after t = {raw.duration_s:.1f} s")
    return raw
