"""The offboard side's MAVLink adapter: with :mod:`.framing` (the control step's own framing),
the only modules here that import pymavlink.

* :func:`connect` goes through ``mavutil.mavlink_connection`` (``udpin:``, ``udpout:``, ``tcp:``,
  serial devices), MAVLink 2 signed with a passphrase's key if given; :func:`receive` reads
  what arrives; :class:`LogStream` reads ``.tlog`` files with mavutil's ``mavlogfile``.
* :class:`TlogWriter` writes a MAVProxy-compatible ``.tlog`` (8-byte big-endian microseconds
  since the Unix epoch, then the raw frame), flushed by its owner once per loop iteration.
* The codec functions translate messages to and from the paper's frames through
  :mod:`smc_offboard.core.frames` and are pure (no sockets): they are tested without a link.
"""

from __future__ import annotations

import hashlib
import math
import os
import select
import socket
import struct
import time
from collections.abc import Container, Iterator, Sequence
from pathlib import Path
from typing import IO, Any

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

from smc_offboard.core import frames  # noqa: E402
from smc_offboard.core.types import Vec3  # noqa: E402
from smc_offboard.wire.framing import FramePacker, parse_datagram  # noqa: E402
from smc_offboard.wire.log_schema import SMC_ARRAY_ID, SMC_ARRAY_NAME, SMC_FIELDS  # noqa: E402

Message = Any  # a pymavlink MAVLink_message (pymavlink ships no type information)
MAVLink = Any  # a pymavlink MAVLink encoder/decoder

#: Identity of the offboard process on the wire (MAV_COMP_ID_ONBOARD_COMPUTER).
OFFBOARD_SYSID = 1
OFFBOARD_COMPID = 191


def connect(url: str, source_system: int = OFFBOARD_SYSID,
            source_component: int = OFFBOARD_COMPID, signing_passphrase: str | None = None) -> Any:
    """A MAVLink 2 connection from a pymavlink connection string; a serial device may carry
    its baud rate MAVProxy-style, ``/dev/ttyACM0,921600`` (default 57600). With
    ``signing_passphrase`` every message sent is signed and only messages signed with the same
    key are taken (:func:`signing_key`)."""
    device, baud = serial_device(url)
    conn = mavutil.mavlink_connection(device, baud=baud, source_system=source_system,
                                      source_component=source_component, dialect="ardupilotmega",
                                      autoreconnect=True)
    sock = getattr(conn, "port", None)
    if isinstance(sock, socket.socket) and sock.type == socket.SOCK_DGRAM:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)  # bursts (param lists)
    if signing_passphrase is not None:
        conn.setup_signing(signing_key(signing_passphrase), sign_outgoing=True, link_id=0)
    return conn


def signing_key(passphrase: str) -> bytes:
    """The MAVLink 2 signing key of a passphrase: its SHA-256, as MAVProxy's ``signing setup``
    and ``smc-sitl --signing-key`` make it."""
    return hashlib.sha256(passphrase.encode()).digest()


def receive(conn: Any, timeout_s: float, spin_s: float = 0.0,
            decoded: Container[int] | None = None) -> list[Message]:
    """Every message that arrives within ``timeout_s`` (then all that is already queued).

    For a UDP listener it reads whole datagrams and parses each with :func:`parse_datagram`
    (a PX4-like peer packs one step's frames into one datagram; ``decoded``: the message ids
    decoded at once, None for all), keeping mavutil's record of the peers it replies to; the
    first ``spin_s`` of the wait polls instead of sleeping (a lockstep peer answers within a
    fraction of a millisecond, less than a wake-up costs). Any other connection goes through
    ``recv_match``.
    """
    sock = getattr(conn, "port", None)
    if not (isinstance(conn, mavutil.mavudp) and conn.udp_server
            and isinstance(sock, socket.socket)):
        out = []
        msg = conn.recv_match(blocking=True, timeout=timeout_s)
        while msg is not None:
            out.append(msg)
            msg = conn.recv_match(blocking=False)
        return out
    if spin_s <= 0.0:  # one wait: a wake-up and a system call per datagram burst
        if not select.select([sock], [], [], timeout_s)[0]:
            return []
    else:
        end = time.perf_counter() + min(spin_s, timeout_s)
        while not select.select([sock], [], [], 0.0)[0]:
            if time.perf_counter() >= end:
                if not select.select([sock], [], [], max(timeout_s - spin_s, 0.0))[0]:
                    return []
                break
    out = []
    while True:
        try:
            data, peer = sock.recvfrom(65535)
        except (BlockingIOError, InterruptedError):
            return out
        except ConnectionRefusedError:
            continue
        conn.clients.add(peer)
        conn.clients_last_alive[peer] = time.time()
        out.extend(parse_datagram(conn.mav, data, decoded))


def serial_device(url: str) -> tuple[str, int]:
    """``DEVICE,BAUD`` -> (DEVICE, BAUD); anything else is passed on with 57600."""
    head, sep, tail = url.rpartition(",")
    if sep and tail.isdigit() and ":" not in head:
        return head, int(tail)
    return url, 57600


def local_port(conn: Any) -> int:
    """The UDP port a ``udpin:`` connection is bound to (after binding port 0)."""
    return int(conn.port.getsockname()[1])


class LogStream:
    """The messages of a ``.tlog`` as ``(tlog timestamp s, message)``, and where reading stopped.

    A plain ``mavlogfile`` (the factory would build a ``mavmmaplog``, which indexes the whole
    file before the first message); the loop is ``mavlogfile.recv_msg``'s (an 8-byte timestamp,
    then ``parse_char`` on the bytes the parser asks for) without its per-message bookkeeping
    (``post_message``), which took a third of the time; after ``BAD_DATA`` it skips forward
    to a timestamp within 3 days of the last good one, as ``mavlogfile`` does. ``BAD_DATA``
    fragments (corrupted bytes) are yielded like messages; :attr:`pending` counts the bytes of
    an incomplete last message or timestamp (a truncated file).
    """

    _STAMP = struct.Struct(">Q")
    RESYNC_WINDOW_S = 3 * 24 * 3600.0

    def __init__(self, path: str | Path) -> None:
        mavutil.set_dialect("ardupilotmega")
        self._conn = mavutil.mavlogfile(str(path), robust_parsing=True)
        self._tail = 0

    def __iter__(self) -> Iterator[tuple[float, Message]]:
        read, mav, unpack = self._conn.f.read, self._conn.mav, self._STAMP.unpack
        last_t, after_bad = None, False
        while True:
            stamp = read(8)
            if len(stamp) < 8:
                self._tail = len(stamp)
                return
            t = unpack(stamp)[0] * 1e-6
            if after_bad and last_t is not None:  # re-align on a plausible timestamp
                while abs(t - last_t) > self.RESYNC_WINDOW_S and (c := read(1)):
                    stamp = stamp[1:] + c
                    t = unpack(stamp)[0] * 1e-6
            msg = None
            while msg is None:
                chunk = read(mav.bytes_needed())
                if not chunk:
                    return
                msg = mav.parse_char(chunk)
            after_bad = msg.get_type() == "BAD_DATA"
            if not after_bad:
                last_t = t
            yield t, msg

    @property
    def offset(self) -> int:
        """Bytes read so far."""
        return int(self._conn.f.tell())

    @property
    def size(self) -> int:
        return int(self._conn.filesize)

    @property
    def pending(self) -> int:
        return int(self._conn.mav.buf_len()) + self._tail

    def close(self) -> None:
        self._conn.close()


class TlogWriter:
    """Append messages to a ``.tlog`` with wall-clock timestamps.

    The owner calls :meth:`flush` once per loop iteration (the offboard flight does, after each
    control step), so a crash or Ctrl-C keeps everything written up to the last iteration.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._f: IO[bytes] = open(self.path, "wb")  # noqa: SIM115

    _STAMP = struct.Struct(">Q")

    def write(self, msg: Message, unix_time_s: float | None = None) -> None:
        buf = msg.get_msgbuf()
        if not buf:
            return
        usec = int((time.time() if unix_time_s is None else unix_time_s) * 1e6)
        self._f.write(self._STAMP.pack(usec) + bytes(buf))

    def write_many(self, msgs: Sequence[Message]) -> None:
        """Messages received together, under one time stamp, in one write."""
        stamp = self._STAMP.pack(int(time.time() * 1e6))
        self._f.write(b"".join(stamp + bytes(buf) for m in msgs if (buf := m.get_msgbuf())))

    def write_frame(self, buf: bytes) -> None:
        """One frame's bytes, stamped now."""
        self._f.write(self._STAMP.pack(int(time.time() * 1e6)) + buf)

    def flush(self) -> None:
        self._f.flush()

    def close(self) -> None:
        if not self._f.closed:
            self._f.flush()
            self._f.close()


def packer(source_system: int = OFFBOARD_SYSID, source_component: int = OFFBOARD_COMPID) -> (
        MAVLink):
    """A MAVLink 2 encoder with no transport, for messages that only go into the log."""
    m = mavlink.MAVLink(None, srcSystem=source_system, srcComponent=source_component)
    m.robust_parsing = True
    return m


def pack(m: MAVLink, msg: Message) -> Message:
    """Give ``msg`` its wire bytes (sequence number, CRC) without sending it."""
    msg.pack(m)
    m.seq = (m.seq + 1) % 256
    return msg


# ------------------------------------------------------------------------------- decoding
def _finite(*vals: float) -> bool:
    return all(map(math.isfinite, vals))


def attitude_enu(msg: Message) -> tuple[Vec3, Vec3] | None:
    """ATTITUDE (FRD w.r.t. NED) -> (Euler ENU/FLU, body rates FLU); None if not finite."""
    e = (msg.roll, msg.pitch, msg.yaw)
    w = (msg.rollspeed, msg.pitchspeed, msg.yawspeed)
    if not _finite(*e, *w):
        return None
    return frames.euler_ned_to_enu(e), frames.frd_to_flu(w)


def attitude_quaternion_enu(msg: Message) -> tuple[Vec3, Vec3] | None:
    """ATTITUDE_QUATERNION -> (Euler ENU/FLU, body rates FLU); None if not finite or zero."""
    q = (msg.q1, msg.q2, msg.q3, msg.q4)
    w = (msg.rollspeed, msg.pitchspeed, msg.yawspeed)
    if not _finite(*q, *w):
        return None
    try:
        q_enu = frames.quat_ned_to_enu(frames.quat_normalise(q))
    except ValueError:
        return None
    return frames.euler_from_quat(q_enu), frames.frd_to_flu(w)


def local_position_enu(msg: Message) -> tuple[Vec3, Vec3] | None:
    """LOCAL_POSITION_NED -> (position ENU, velocity ENU); None if not finite."""
    p = (msg.x, msg.y, msg.z)
    v = (msg.vx, msg.vy, msg.vz)
    if not _finite(*p, *v):
        return None
    return frames.ned_to_enu(p), frames.ned_to_enu(v)


#: Where the local frame of an autopilot sits on the earth: (lat deg, lon deg, alt m AMSL) of
#: its home and the home's local NED position (HOME_POSITION).
Home = tuple[tuple[float, float, float], Vec3]


def home_position(msg: Message) -> Home | None:
    """HOME_POSITION -> ((lat, lon, alt AMSL), local NED of home); None if not finite."""
    geo = (msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3)
    local = (msg.x, msg.y, msg.z)
    if not _finite(*geo, *local):
        return None
    return geo, local


#: HIL_STATE_QUATERNION's position resolution: 1e-7 deg of latitude (m; longitude finer), mm.
HIL_LAT_RESOLUTION_M = math.radians(1e-7) * frames.EARTH_RADIUS_M
HIL_ALT_RESOLUTION_M = 1e-3
HIL_VEL_RESOLUTION_M_S = 1e-2


def hil_state_enu(msg: Message, home: Home) -> tuple[float, Vec3, Vec3, Vec3, Vec3] | None:
    """HIL_STATE_QUATERNION (a simulator's ground truth) -> (time s, position ENU, velocity ENU,
    Euler ENU/FLU, body rates FLU), the position from lat / lon / alt about ``home``; None if
    not finite. Units as pymavlink defines them: degE7, mm, cm/s, rad/s, q NED->FRD."""
    q = tuple(msg.attitude_quaternion)
    w = (msg.rollspeed, msg.pitchspeed, msg.yawspeed)
    if not _finite(*q, *w):
        return None
    try:
        euler = frames.euler_from_quat(frames.quat_ned_to_enu(frames.quat_normalise(q)))  # type: ignore[arg-type]
    except ValueError:
        return None
    (lat0, lon0, alt0), (hx, hy, hz) = home
    n, e, d = frames.geodetic_to_ned(msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3, lat0,
                                     lon0, alt0)
    pos = frames.ned_to_enu((n + hx, e + hy, d + hz))
    vel = frames.ned_to_enu((msg.vx * 1e-2, msg.vy * 1e-2, msg.vz * 1e-2))
    return msg.time_usec * 1e-6, pos, vel, euler, frames.frd_to_flu(w)


def smc_values(msg: Message) -> dict[str, float] | None:
    """The offboard's internals of a ``DEBUG_FLOAT_ARRAY`` named ``SMC``, else None."""
    if msg.get_type() != "DEBUG_FLOAT_ARRAY" or msg.array_id != SMC_ARRAY_ID:
        return None
    name = msg.name.decode() if isinstance(msg.name, bytes) else msg.name
    if name.rstrip("\x00") != SMC_ARRAY_NAME:
        return None
    return dict(zip(SMC_FIELDS, msg.data[:len(SMC_FIELDS)], strict=True))


def smc_array(time_usec: int, data: Sequence[float]) -> Message:
    """A ``DEBUG_FLOAT_ARRAY`` carrying ``data``: :data:`SMC_FIELDS`' values in that order."""
    return mavlink.MAVLink_debug_float_array_message(time_usec, _SMC_NAME, SMC_ARRAY_ID,
                                                     [*_smc_data(data), *_SMC_PAD])


def smc_frame(m: MAVLink, time_usec: int, data: Sequence[float]) -> bytes:
    """:func:`smc_array`'s wire bytes as ``m`` packs them (its sequence number advances),
    without building the message."""
    buf = _SMC_FRAME.frame(m, time_usec, SMC_ARRAY_ID, _SMC_NAME, *_smc_data(data), *_SMC_PAD)
    m.seq = (m.seq + 1) % 256
    return buf


def _smc_data(data: Sequence[float]) -> Sequence[float]:
    if len(data) != len(SMC_FIELDS):
        raise ValueError(f"{len(data)} values for the {len(SMC_FIELDS)} of SMC_FIELDS")
    return data


_SMC_NAME = SMC_ARRAY_NAME.encode()
_SMC_PAD = (0.0,) * (58 - len(SMC_FIELDS))
_SMC_FRAME = FramePacker(mavlink.MAVLink_debug_float_array_message)
_SETPOINT = mavlink.MAVLink_set_attitude_target_message
_SETPOINT_FRAME = FramePacker(_SETPOINT)


def send(conn: Any, msg: Message) -> bytes:
    """``conn.mav.send(msg)``, its wire bytes returned; an unsigned SET_ATTITUDE_TARGET (each
    control step's setpoint) framed by :class:`FramePacker` (the same bytes, the message
    object left unpacked)."""
    mav = conn.mav
    if type(msg) is not _SETPOINT or mav.signing.sign_outgoing:
        mav.send(msg)
        return bytes(msg.get_msgbuf())
    q = msg.q
    buf = _SETPOINT_FRAME.frame(mav, msg.time_boot_ms, q[0], q[1], q[2], q[3],
                                msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate,
                                msg.thrust, msg.target_system, msg.target_component,
                                msg.type_mask)
    mav.file.write(buf)
    mav.seq = (mav.seq + 1) % 256
    mav.total_packets_sent += 1
    mav.total_bytes_sent += len(buf)
    return buf


STATUSTEXT_LEN = 50


def statustext_chunks(m: MAVLink, severity: int, text: str, text_id: int = 1) -> list[Message]:
    """STATUSTEXT messages for ``text``: one if it fits in 50 bytes, else MAVLink 2 chunks
    (``id`` = ``text_id``, ``chunk_seq`` 0, 1, ...; the last one shorter than 50 bytes)."""
    raw = text.encode()
    if len(raw) <= STATUSTEXT_LEN:
        return [m.statustext_encode(severity, raw)]
    parts = [raw[i:i + STATUSTEXT_LEN] for i in range(0, len(raw) + 1, STATUSTEXT_LEN)]
    return [m.statustext_encode(severity, part, text_id, k) for k, part in enumerate(parts)]


def statustext_str(msg: Message) -> str:
    """STATUSTEXT text without padding."""
    t = msg.text
    if isinstance(t, bytes):
        t = t.decode("utf-8", "replace")
    return t.rstrip("\x00")


def enum_name(enum: str, value: int) -> str:
    """``MAV_TYPE`` 13 -> ``HEXAROTOR``; unknown values as the number."""
    entry = mavlink.enums.get(enum, {}).get(value)
    return entry.name.removeprefix(f"{enum}_") if entry is not None else str(value)


_NAN3: Vec3 = (math.nan, math.nan, math.nan)
MAV_FRAME_LOCAL_NED = 1


def _or_nan(v: float, ignored: bool) -> float:
    return math.nan if ignored or not math.isfinite(v) else float(v)


def position_target_enu(msg: Message) -> tuple[Vec3, float] | None:
    """(SET_)POSITION_TARGET_LOCAL_NED -> (position ENU, yaw ENU); NaN where ignored by
    ``type_mask`` or not finite; None unless in MAV_FRAME_LOCAL_NED."""
    if msg.coordinate_frame != MAV_FRAME_LOCAL_NED:
        return None
    m = msg.type_mask
    ned = (_or_nan(msg.x, bool(m & 1)), _or_nan(msg.y, bool(m & 2)), _or_nan(msg.z, bool(m & 4)))
    yaw = _or_nan(msg.yaw, bool(m & 1024))
    yaw_enu = frames.euler_ned_to_enu((0.0, 0.0, yaw))[2] if math.isfinite(yaw) else math.nan
    return frames.ned_to_enu(ned), yaw_enu


def attitude_target_enu(msg: Message) -> tuple[Vec3, Vec3, float]:
    """(SET_)ATTITUDE_TARGET -> (Euler ENU/FLU, body rates FLU, thrust 0..1); NaN where ignored
    by ``type_mask`` (1/2/4 rates, 64 thrust, 128 attitude) or not finite."""
    m = msg.type_mask
    euler = _NAN3
    if not m & 128 and _finite(*msg.q):
        try:
            euler = frames.euler_from_quat(frames.quat_ned_to_enu(frames.quat_normalise(
                tuple(msg.q))))
        except ValueError:
            euler = _NAN3
    rates = _NAN3
    w = (msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate)
    if not m & 7 and _finite(*w):
        rates = frames.frd_to_flu(w)
    return euler, rates, _or_nan(msg.thrust, bool(m & 64))


def actuator_controls_flu(msg: Message) -> tuple[Vec3, float] | None:
    """(SET_)ACTUATOR_CONTROL_TARGET group 0 -> (normalised torques FLU, throttle 0..1)."""
    if msg.group_mlx != 0:
        return None
    c = msg.controls
    return frames.frd_to_flu((c[0], c[1], c[2])), float(c[3])


SERVO_CHANNELS = 8


def servo_outputs_us(msg: Message) -> tuple[float, ...]:
    """SERVO_OUTPUT_RAW channels 1-8 (us; 0 = unused)."""
    return tuple(float(getattr(msg, f"servo{i}_raw")) for i in range(1, SERVO_CHANNELS + 1))


# ------------------------------------------------------------------------------- encoding
MAV_CMD_COMPONENT_ARM_DISARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
MAV_CMD_DO_SET_MODE = mavlink.MAV_CMD_DO_SET_MODE
MAV_CMD_SET_MESSAGE_INTERVAL = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
MAV_CMD_REQUEST_MESSAGE = mavlink.MAV_CMD_REQUEST_MESSAGE
MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES = mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES
MAV_RESULT_ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
MAV_RESULT_IN_PROGRESS = mavlink.MAV_RESULT_IN_PROGRESS
MAV_LANDED_STATE_ON_GROUND = mavlink.MAV_LANDED_STATE_ON_GROUND
MAV_LANDED_STATE_IN_AIR = mavlink.MAV_LANDED_STATE_IN_AIR
MAV_SEVERITY_INFO = mavlink.MAV_SEVERITY_INFO
MESSAGE_IDS = {"ATTITUDE": mavlink.MAVLINK_MSG_ID_ATTITUDE,
               "ATTITUDE_QUATERNION": mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
               "LOCAL_POSITION_NED": mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
               "EXTENDED_SYS_STATE": mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
               "HIL_STATE_QUATERNION": mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION,
               "HOME_POSITION": mavlink.MAVLINK_MSG_ID_HOME_POSITION,
               "GPS_GLOBAL_ORIGIN": mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN,
               "AUTOPILOT_VERSION": mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
               "ATTITUDE_TARGET": mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET,
               "ACTUATOR_CONTROL_TARGET": mavlink.MAVLINK_MSG_ID_ACTUATOR_CONTROL_TARGET,
               "SERVO_OUTPUT_RAW": mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW}


def message_ids(names: Sequence[str]) -> frozenset[int]:
    """The MAVLink ids of the messages ``names`` (``HEARTBEAT``, ...)."""
    return frozenset(getattr(mavlink, f"MAVLINK_MSG_ID_{name}") for name in names)


def mav_result_name(result: int) -> str:
    """``MAV_RESULT_DENIED`` and so on; unknown values as a number."""
    entry = mavlink.enums["MAV_RESULT"].get(result)
    return entry.name if entry is not None else f"MAV_RESULT({result})"


def command_name(command: int) -> str:
    entry = mavlink.enums["MAV_CMD"].get(command)
    return entry.name if entry is not None else f"MAV_CMD({command})"


def heartbeat_onboard() -> Message:
    """HEARTBEAT of an onboard (companion) computer: type ONBOARD_CONTROLLER, no autopilot."""
    return mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
                                             mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                             mavlink.MAV_STATE_ACTIVE, 3)


def command_long(target: tuple[int, int], command: int, params: tuple[float, ...],
                 confirmation: int = 0) -> Message:
    p = tuple(params) + (0.0,) * (7 - len(params))
    return mavlink.MAVLink_command_long_message(target[0], target[1], command, confirmation, *p)


def actuator_control_target(time_usec: int, target: tuple[int, int],
                            controls: tuple[float, float, float, float]) -> Message:
    """SET_ACTUATOR_CONTROL_TARGET, group 0: roll, pitch, yaw, throttle."""
    return mavlink.MAVLink_set_actuator_control_target_message(
        time_usec, 0, target[0], target[1], [*controls, 0.0, 0.0, 0.0, 0.0])


def attitude_target(time_boot_ms: int, target: tuple[int, int], type_mask: int,
                    q: tuple[float, float, float, float], rates_frd: Vec3,
                    thrust: float) -> Message:
    """SET_ATTITUDE_TARGET (q: NED -> FRD, w x y z; thrust 0..1)."""
    return mavlink.MAVLink_set_attitude_target_message(
        time_boot_ms & 0xFFFFFFFF, target[0], target[1], type_mask, list(q), rates_frd[0],
        rates_frd[1], rates_frd[2], thrust)


def position_target_local_ned(time_boot_ms: int, target: tuple[int, int], type_mask: int,
                              pos_ned: Vec3, vel_ned: Vec3, acc_ned: Vec3, yaw_ned: float,
                              yaw_rate_ned: float = 0.0) -> Message:
    """SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED (m, m/s, m/s^2, rad, rad/s);
    ``type_mask`` bits 1/2/4 position, 8/16/32 velocity, 64/128/256 acceleration, 1024 yaw,
    2048 yaw rate ignored."""
    return mavlink.MAVLink_set_position_target_local_ned_message(
        time_boot_ms & 0xFFFFFFFF, target[0], target[1], MAV_FRAME_LOCAL_NED, type_mask,
        *pos_ned, *vel_ned, *acc_ned, yaw_ned, yaw_rate_ned)


def statustext(text: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> Message:
    return mavlink.MAVLink_statustext_message(severity, text.encode()[:50])


# ------------------------------------------------------------------------------- parameters
MAV_PARAM_TYPE_INT32 = mavlink.MAV_PARAM_TYPE_INT32
MAV_PARAM_TYPE_REAL32 = mavlink.MAV_PARAM_TYPE_REAL32
_INT_TYPES = (mavlink.MAV_PARAM_TYPE_UINT8, mavlink.MAV_PARAM_TYPE_INT8,
              mavlink.MAV_PARAM_TYPE_UINT16, mavlink.MAV_PARAM_TYPE_INT16,
              mavlink.MAV_PARAM_TYPE_UINT32, mavlink.MAV_PARAM_TYPE_INT32)


def _name(raw: str | bytes) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return raw.rstrip("\x00")


def param_request_read(target: tuple[int, int], name: str) -> Message:
    """PARAM_REQUEST_READ by name (param_index -1)."""
    return mavlink.MAVLink_param_request_read_message(target[0], target[1], name.encode(), -1)


def param_set(target: tuple[int, int], name: str, value: float, param_type: int,
              bytewise: bool) -> Message:
    """PARAM_SET; an integer type is sent as its bytes in the float (PX4's
    MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE) or cast to float (ArduPilot, C cast)."""
    v = float(value)
    if bytewise and param_type in _INT_TYPES:
        v = struct.unpack("<f", struct.pack("<i", int(value)))[0]
    return mavlink.MAVLink_param_set_message(target[0], target[1], name.encode(), v, param_type)


def param_value(msg: Message, bytewise: bool) -> tuple[str, float, int]:
    """PARAM_VALUE -> (name, value, MAV_PARAM_TYPE); integer types decoded bytewise (PX4) or
    from the float (ArduPilot)."""
    v = float(msg.param_value)
    if bytewise and msg.param_type in _INT_TYPES:
        v = float(struct.unpack("<i", struct.pack("<f", v))[0])
    return _name(msg.param_id), v, int(msg.param_type)
