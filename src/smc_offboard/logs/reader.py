"""One pass over a ``.tlog``: message counts, sequence statistics and time series in the paper's
frames (decoded by :mod:`smc_offboard.wire.link`), plus where and why reading stopped.

Times: ``t`` is the tlog timestamp in seconds from the first message; ``boot_s`` is the sender's
own clock (``time_boot_ms`` / ``time_usec``), used to line telemetry up with the SMC arrays.
A tlog timestamp that jumps back by more than 1 s or ahead by more than an hour (corruption) is
replaced by the previous good one and counted (after 50 such in a row, the clock follows them:
a real gap); smaller steps back are held at the previous time, so that ``t`` never decreases.
"""

from __future__ import annotations

import itertools
import math
import statistics
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from smc_offboard.core import frames
from smc_offboard.wire import link
from smc_offboard.wire.log_schema import SMC_FIELDS

MOTOR_COLUMNS = tuple(f"m{i}" for i in range(1, 9))
#: A motor's PWM range (us) where a log does not give one: PX4's PWM_MAIN_MIN / MAX defaults
#: and ArduPilot SITL's (MOT_PWM_MIN / MAX 0: RC3_MIN / MAX, 1000 / 2000).
PWM_MIN_US, PWM_MAX_US = 1000.0, 2000.0


def mot_pwm_range(params: dict[str, float]) -> tuple[float, float]:
    """ArduPilot's MOT_PWM_MIN / MOT_PWM_MAX of a log's parameters; absent or 0 (ArduPilot's
    "use RC3's range"): :data:`PWM_MIN_US` / :data:`PWM_MAX_US`."""
    return (params.get("MOT_PWM_MIN", 0.0) or PWM_MIN_US,
            params.get("MOT_PWM_MAX", 0.0) or PWM_MAX_US)


#: Columns of each series after ``t``, ``src`` (sysid * 256 + compid) and ``boot_s``.
SERIES_COLUMNS: dict[str, tuple[str, ...]] = {
    "attitude": ("phi", "theta", "psi", "p", "q", "r"),
    "attitude_quaternion": ("phi", "theta", "psi", "p", "q", "r"),
    "local_position": ("x", "y", "z", "vx", "vy", "vz"),
    "position_target": ("x_ref", "y_ref", "z_ref", "psi_ref", "vx_ref", "vy_ref", "vz_ref"),
    "set_position_target": ("target", "x_ref", "y_ref", "z_ref", "psi_ref", "vx_ref", "vy_ref",
                            "vz_ref"),
    "attitude_target": ("phi", "theta", "psi", "p", "q", "r", "thrust"),
    "set_attitude_target": ("target", "phi", "theta", "psi", "p", "q", "r", "thrust"),
    "actuator_control": ("roll", "pitch", "yaw", "throttle"),
    "set_actuator_control": ("target", "roll", "pitch", "yaw", "throttle"),
    "servo_output": tuple(f"servo{i}_us" for i in range(1, link.SERVO_CHANNELS + 1)),
    "smc": SMC_FIELDS,
    "timesync": ("tc1", "ts1"),
    # Filled by the ULog and DataFlash readers only (a tlog carries them in the kinds above):
    "rate_target": ("p", "q", "r", "thrust"),  # FLU rad/s, collective thrust 0..1
    "body_rates": ("p", "q", "r"),  # the rate estimate on its own time base (FLU rad/s)
    "altitude": ("alt_ref", "alt", "thrust"),  # ArduCopter CTUN: DAlt, Alt (m), ThO (0..1)
    "motors": MOTOR_COLUMNS,  # motor commands normalised to 0..1 (NaN: unused)
}

MAX_BACKSTEP_S = 1.0
MAX_SEQ_GAP = 128
MAX_COUNTERS = 4
MAX_JUMP_S = 3600.0
_ANCHOR_SAMPLES = 32
_REANCHOR_AFTER = 50


@dataclass(frozen=True)
class Heartbeat:
    t: float
    sysid: int
    compid: int
    type: int
    autopilot: int
    base_mode: int
    custom_mode: int
    system_status: int


@dataclass(frozen=True)
class StatusText:
    t: float
    sysid: int
    compid: int
    severity: int
    text: str
    #: A single 50-byte STATUSTEXT: the sender may have cut a longer text.
    maybe_cut: bool = False


@dataclass
class SourceStats:
    """Messages from one (sysid, compid) and those its sequence numbers say were lost.

    A sender may interleave several independent sequence counters (one per link, as
    QGroundControl does in its own tlogs): each message continues the counter it is closest
    ahead of (within :data:`MAX_SEQ_GAP`), otherwise it starts a new one (at most
    :data:`MAX_COUNTERS`).
    """

    received: int = 0
    lost: int = 0
    counters: list[int] = field(default_factory=list)

    def add(self, seq: int) -> None:
        self.received += 1
        c = self.counters
        if c and (seq - c[0]) % 256 == 1:  # the common case
            c[0] = seq
            return
        if seq in c:  # a duplicate
            c.remove(seq)
            c.insert(0, seq)
            return
        gaps = [(seq - last) % 256 for last in c]
        best = min(range(len(c)), key=gaps.__getitem__, default=-1)
        if best >= 0 and gaps[best] < MAX_SEQ_GAP:
            self.lost += gaps[best] - 1
            c.pop(best)
        elif len(c) >= MAX_COUNTERS:
            c.pop()
        c.insert(0, seq)


@dataclass(frozen=True)
class Series:
    """Rows of one message kind: ``t``, ``src``, ``boot_s`` and the kind's columns."""

    t: np.ndarray
    src: np.ndarray
    boot_s: np.ndarray
    cols: dict[str, np.ndarray]

    def __len__(self) -> int:
        return len(self.t)

    def select(self, mask: np.ndarray) -> Series:
        return Series(self.t[mask], self.src[mask], self.boot_s[mask],
                      {k: v[mask] for k, v in self.cols.items()})

    def from_source(self, sysid: int, compid: int) -> Series:
        return self.select(self.src == sysid * 256 + compid)


@dataclass
class RawLog:
    """Everything :func:`read_tlog` took from a file."""

    path: Path
    size_bytes: int
    start_unix_s: float | None = None
    duration_s: float = 0.0
    counts: dict[str, int] = field(default_factory=dict)
    sources: dict[tuple[int, int], SourceStats] = field(default_factory=dict)
    heartbeats: list[Heartbeat] = field(default_factory=list)
    statustexts: list[StatusText] = field(default_factory=list)
    series: dict[str, Series] = field(default_factory=dict)
    bad_data: int = 0
    bad_data_bytes: int = 0
    #: Messages of ids the dialect does not know (their CRC cannot be checked).
    unknown: int = 0
    bad_timestamps: int = 0
    #: Why reading stopped before the end of the file (None: read to the end).
    stopped: str | None = None
    #: Corrupted data that was skipped and reading went on (ULog, DataFlash; a tlog counts
    #: its corruption in ``bad_data``).
    corrupt: str | None = None
    #: ``tlog``, ``ulog`` or ``dataflash``.
    format: str = "tlog"
    #: What each series kind was read from when that is not the MAVLink message of its name
    #: (e.g. ``position_target``: ``vehicle_local_position_setpoint`` in a ULog).
    names: dict[str, str] = field(default_factory=dict)
    #: Log times (s) of every message, per message kind (MAVLink message, ULog topic,
    #: DataFlash message): the message-rate and gap timeline.
    msg_times: dict[str, np.ndarray] = field(default_factory=dict)
    #: Logging dropouts the file itself records: (t s, duration s) (ULog).
    dropouts: list[tuple[float, float]] = field(default_factory=list)
    #: Autopilot parameters found in the log (ULog, DataFlash PARM).
    params: dict[str, float] = field(default_factory=dict)
    #: The firmware the log names (ULog ``ver_sw`` / ``sys_name``, DataFlash VER / MSG).
    firmware: str | None = None

    @property
    def messages(self) -> int:
        """Messages of known types (BAD_DATA and unknown ids not included)."""
        return sum(self.counts.values()) - self.bad_data - self.unknown


Row = tuple[float, ...]
_Decoder = Callable[[link.Message], Row | None]


def _boot_ms(msg: link.Message) -> float:
    return msg.time_boot_ms * 1e-3


def _boot_us(msg: link.Message) -> float:
    return msg.time_usec * 1e-6


def _target(msg: link.Message) -> float:
    return float(msg.target_system * 256 + msg.target_component)


def _attitude(msg: link.Message) -> Row | None:
    d = link.attitude_enu(msg)
    return None if d is None else (_boot_ms(msg), *d[0], *d[1])


def _attitude_quaternion(msg: link.Message) -> Row | None:
    d = link.attitude_quaternion_enu(msg)
    return None if d is None else (_boot_ms(msg), *d[0], *d[1])


def _local_position(msg: link.Message) -> Row | None:
    d = link.local_position_enu(msg)
    return None if d is None else (_boot_ms(msg), *d[0], *d[1])


def _velocity_target_enu(msg: link.Message) -> tuple[float, float, float]:
    """The velocity of a (SET_)POSITION_TARGET_LOCAL_NED in ENU; NaN where ``type_mask`` bits
    8/16/32 ignore it."""
    m = msg.type_mask
    ned = tuple(math.nan if m & bit or not math.isfinite(v) else float(v)
                for bit, v in ((8, msg.vx), (16, msg.vy), (32, msg.vz)))
    return frames.ned_to_enu(ned)  # type: ignore[arg-type]


def _position_target(msg: link.Message) -> Row | None:
    d = link.position_target_enu(msg)
    return None if d is None else (_boot_ms(msg), *d[0], d[1], *_velocity_target_enu(msg))


def _set_position_target(msg: link.Message) -> Row | None:
    d = link.position_target_enu(msg)
    return None if d is None else (_boot_ms(msg), _target(msg), *d[0], d[1],
                                   *_velocity_target_enu(msg))


def _attitude_target(msg: link.Message) -> Row | None:
    e, w, thrust = link.attitude_target_enu(msg)
    return (_boot_ms(msg), *e, *w, thrust)


def _set_attitude_target(msg: link.Message) -> Row | None:
    e, w, thrust = link.attitude_target_enu(msg)
    return (_boot_ms(msg), _target(msg), *e, *w, thrust)


def _actuator_control(msg: link.Message) -> Row | None:
    d = link.actuator_controls_flu(msg)
    return None if d is None else (_boot_us(msg), *d[0], d[1])


def _set_actuator_control(msg: link.Message) -> Row | None:
    d = link.actuator_controls_flu(msg)
    return None if d is None else (_boot_us(msg), _target(msg), *d[0], d[1])


def _servo_output(msg: link.Message) -> Row | None:
    return (_boot_us(msg), *link.servo_outputs_us(msg)) if msg.port == 0 else None


def _smc(msg: link.Message) -> Row | None:
    d = link.smc_values(msg)
    return None if d is None else (_boot_us(msg), *d.values())


def _timesync(msg: link.Message) -> Row | None:
    return (math.nan, float(msg.tc1), float(msg.ts1))


DECODERS: dict[str, tuple[str, _Decoder]] = {
    "ATTITUDE": ("attitude", _attitude),
    "ATTITUDE_QUATERNION": ("attitude_quaternion", _attitude_quaternion),
    "LOCAL_POSITION_NED": ("local_position", _local_position),
    "POSITION_TARGET_LOCAL_NED": ("position_target", _position_target),
    "SET_POSITION_TARGET_LOCAL_NED": ("set_position_target", _set_position_target),
    "ATTITUDE_TARGET": ("attitude_target", _attitude_target),
    "SET_ATTITUDE_TARGET": ("set_attitude_target", _set_attitude_target),
    "ACTUATOR_CONTROL_TARGET": ("actuator_control", _actuator_control),
    "SET_ACTUATOR_CONTROL_TARGET": ("set_actuator_control", _set_actuator_control),
    "SERVO_OUTPUT_RAW": ("servo_output", _servo_output),
    "DEBUG_FLOAT_ARRAY": ("smc", _smc),
    "TIMESYNC": ("timesync", _timesync),
}


class _Clock:
    """Guards tlog timestamps against corruption (see the module docstring)."""

    def __init__(self, first: list[float]) -> None:
        mid = statistics.median(first) if first else math.nan
        self.last = min((t for t in first if abs(t - mid) <= MAX_JUMP_S), default=math.nan)
        self.rejected = 0
        self.run = 0

    def __call__(self, t: float) -> float:
        if self.last - MAX_BACKSTEP_S <= t <= self.last + MAX_JUMP_S or not math.isfinite(
                self.last):
            self.last, self.run = max(t, self.last), 0
            return self.last
        self.rejected += 1
        self.run += 1
        if self.run >= _REANCHOR_AFTER and math.isfinite(t):  # a real gap, not corruption
            self.last, self.run = t, 0
        return self.last


class _StatusTexts:
    """STATUSTEXT with MAVLink 2 chunks (``id`` != 0) joined in ``chunk_seq`` order; a chunk
    shorter than 50 bytes ends its text."""

    def __init__(self) -> None:
        self.done: list[StatusText] = []
        self.open: dict[tuple[int, int, int], tuple[float, int, dict[int, str]]] = {}

    def add(self, t: float, src: tuple[int, int], msg: link.Message) -> None:
        text = link.statustext_str(msg)
        text_id = getattr(msg, "id", 0)
        if not text_id:
            self.done.append(StatusText(t, *src, msg.severity, text,
                                        len(text) >= link.STATUSTEXT_LEN))
            return
        key = (*src, text_id)
        parts = self.open.setdefault(key, (t, msg.severity, {}))[2]
        parts[msg.chunk_seq] = text
        if len(text) < link.STATUSTEXT_LEN:
            self._close(key)

    def _close(self, key: tuple[int, int, int]) -> None:
        t0, severity, parts = self.open.pop(key)
        self.done.append(StatusText(t0, key[0], key[1], severity,
                                    "".join(parts[k] for k in sorted(parts))))

    def finish(self) -> list[StatusText]:
        for key in list(self.open):
            self._close(key)
        return sorted(self.done, key=lambda s: s.t)


def _finish(rows: dict[str, list[Row]]) -> dict[str, Series]:
    out = {}
    for kind, names in SERIES_COLUMNS.items():
        a = np.asarray(rows[kind], dtype=float).reshape(-1, 3 + len(names))
        out[kind] = Series(a[:, 0], a[:, 1].astype(int), a[:, 2],
                           {n: a[:, 3 + i] for i, n in enumerate(names)})
    return out


def read_tlog(path: str | Path, progress: Callable[[int], None] | None = None) -> RawLog:
    """Read a whole ``.tlog``; never raises for bad content (see :attr:`RawLog.stopped`);
    ``progress(bytes_read)`` is called every 65,536 messages."""
    path = Path(path)
    raw = RawLog(path, path.stat().st_size)
    rows: dict[str, list[Row]] = {k: [] for k in SERIES_COLUMNS}
    counts: dict[str, int] = {}
    stream = link.LogStream(path)
    it = iter(stream)
    clock = _Clock([])
    texts = _StatusTexts()
    times: dict[str, list[float]] = {}
    n_seen = 0
    t = t0 = math.nan
    try:
        head = list(itertools.islice(it, _ANCHOR_SAMPLES))
        clock = _Clock([t for t, m in head if m.get_type() != "BAD_DATA"
                        and not m.get_type().startswith("UNKNOWN")])
        sources = raw.sources
        for t_log, msg in itertools.chain(head, it):
            kind = msg.get_type()
            counts[kind] = counts.get(kind, 0) + 1
            n_seen += 1
            if progress is not None and not n_seen & 0xFFFF:
                progress(stream.offset)
            if kind == "BAD_DATA":
                raw.bad_data += 1
                raw.bad_data_bytes += len(msg.get_msgbuf())
                continue
            if kind.startswith("UNKNOWN"):  # no CRC check possible: often corrupted bytes
                raw.unknown += 1
                continue
            t_abs = clock(t_log)
            if raw.start_unix_s is None:
                raw.start_unix_s = t0 = t_abs
            t = t_abs - t0
            kt = times.get(kind)
            if kt is None:
                kt = times[kind] = []
            kt.append(t)
            src = (msg.get_srcSystem(), msg.get_srcComponent())
            s = sources.get(src)
            if s is None:
                s = sources[src] = SourceStats()
            s.add(msg.get_seq())
            dec = DECODERS.get(kind)
            if dec is not None:
                row = dec[1](msg)
                if row is not None:
                    rows[dec[0]].append((t, src[0] * 256 + src[1], *row))
            elif kind == "HEARTBEAT":
                raw.heartbeats.append(Heartbeat(t, *src, msg.type, msg.autopilot, msg.base_mode,
                                                msg.custom_mode, msg.system_status))
            elif kind == "STATUSTEXT":
                texts.add(t, src, msg)
        if stream.pending:
            raw.stopped = (f"truncated: an incomplete message at byte "
                           f"{stream.offset - stream.pending:,} of {stream.size:,}")
    except Exception as exc:  # a corrupted file must not end in a traceback
        raw.stopped = (f"unreadable data ({type(exc).__name__}: {exc}) at byte "
                       f"{stream.offset:,} of {stream.size:,}")
    if raw.stopped is not None and math.isfinite(t):
        raw.stopped += f", after t = {t:.1f} s"
    stream.close()
    raw.statustexts = texts.finish()
    raw.counts = counts
    raw.bad_timestamps = clock.rejected
    raw.duration_s = t if math.isfinite(t) else 0.0
    raw.series = _finish(rows)
    raw.msg_times = {k: np.asarray(v) for k, v in times.items()}
    return raw
