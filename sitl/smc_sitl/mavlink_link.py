"""The SITL's MAVLink adapter, the only SITL module that imports pymavlink.

* :class:`Link`: one UDP socket with a MAVLink ``common`` parser/packer (pymavlink does all
  packing, CRC -- through ``fastcrc`` -- and parsing; MAVLink 1 frames are read too, as PX4
  reads them, replies are MAVLink 2), PX4's partner rule (speak first to a default remote, then
  to the first peer that sent valid MAVLink, and keep it), optional signing.
* Two messages pymavlink's ``common`` lacks, PROTOCOL_VERSION (300) and COMPONENT_METADATA
  (397), declared here the way pymavlink declares its own (pymavlink packs them; CRC_EXTRA from
  the XML definitions, 217 and 182) and registered with the parser.
* Pure translation: :func:`decode` turns a parsed message into a typed inbound value (setpoints
  in ENU/FLU via :mod:`smc_offboard.core.frames`) or raises :class:`BadInputError`; the ``encode_*``
  functions turn a :class:`~smc_sitl.telemetry.Telemetry` or a reply into a message object.
"""

from __future__ import annotations

import math
import socket
import struct
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeAlias

from pymavlink.dialects.v20 import ardupilotmega as _apm2
from pymavlink.dialects.v20 import common as mav2

from smc_offboard.core import frames
from smc_sitl import setpoints as sps
from smc_sitl.mission import MissionItem, Reply, item_from_float
from smc_sitl.setpoints import ActuatorSetpoint, AttitudeSetpoint, PositionSetpoint, Setpoint
from smc_sitl.telemetry import Telemetry

Message: TypeAlias = mav2.MAVLink_message
NAN = math.nan
#: Linux ``IP_RECVERR`` (not in Python's socket module).
IP_RECVERR = 11

#: True when pymavlink computes CRCs with fastcrc (the fast path).
FAST_CRC = mav2.x25crc is mav2._x25crc_fast

MAV_TYPE_QUADROTOR = mav2.MAV_TYPE_QUADROTOR
MAV_AUTOPILOT_PX4 = mav2.MAV_AUTOPILOT_PX4
PARAM_TYPE_REAL32 = mav2.MAV_PARAM_TYPE_REAL32
PARAM_TYPE_INT32 = mav2.MAV_PARAM_TYPE_INT32

#: Messages that must be signed when signing is on (commands, setpoints, modes, uploads).
SIGNED_ONLY = frozenset({mav2.MAVLINK_MSG_ID_COMMAND_LONG, mav2.MAVLINK_MSG_ID_COMMAND_INT,
                         mav2.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET,
                         mav2.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED,
                         mav2.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT,
                         mav2.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET,
                         mav2.MAVLINK_MSG_ID_PARAM_SET, mav2.MAVLINK_MSG_ID_SET_MODE,
                         mav2.MAVLINK_MSG_ID_MISSION_COUNT, mav2.MAVLINK_MSG_ID_MISSION_ITEM_INT,
                         mav2.MAVLINK_MSG_ID_MISSION_ITEM, mav2.MAVLINK_MSG_ID_MISSION_CLEAR_ALL,
                         mav2.MAVLINK_MSG_ID_MISSION_SET_CURRENT,
                         mav2.MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL})


# ----------------------------------------------------------------- messages common lacks
class MAVLinkProtocolVersionMessage(mav2.MAVLink_message):
    """PROTOCOL_VERSION (300): MAVLink versions supported (100 = 1, 200 = 2)."""

    id = 300
    msgname = "PROTOCOL_VERSION"
    fieldnames = ["version", "min_version", "max_version", "spec_version_hash",
                  "library_version_hash"]
    ordered_fieldnames = fieldnames
    fieldtypes = ["uint16_t", "uint16_t", "uint16_t", "uint8_t", "uint8_t"]
    fielddisplays_by_name: dict[str, str] = {}
    fieldenums_by_name: dict[str, str] = {}
    fieldunits_by_name: dict[str, str] = {}
    native_format = bytearray(b"<HHHBB")
    orders = [0, 1, 2, 3, 4]
    lengths = [1, 1, 1, 8, 8]
    array_lengths = [0, 0, 0, 8, 8]
    crc_extra = 217
    unpacker = struct.Struct("<HHH8B8B")
    instance_field = None
    instance_offset = -1

    def __init__(self, version: int, min_version: int, max_version: int,
                 spec_version_hash: bytes | list[int] = b"\0" * 8,
                 library_version_hash: bytes | list[int] = b"\0" * 8) -> None:
        mav2.MAVLink_message.__init__(self, self.id, self.msgname)
        self._fieldnames = self.fieldnames
        self._instance_field = self.instance_field
        self._instance_offset = self.instance_offset
        self.version, self.min_version, self.max_version = version, min_version, max_version
        self.spec_version_hash = list(bytes(spec_version_hash))
        self.library_version_hash = list(bytes(library_version_hash))

    def pack(self, mav: mav2.MAVLink, force_mavlink1: bool = False) -> bytes:
        return self._pack(mav, self.crc_extra, self.unpacker.pack(
            self.version, self.min_version, self.max_version, *self.spec_version_hash,
            *self.library_version_hash), force_mavlink1=force_mavlink1)


class MAVLinkComponentMetadataMessage(mav2.MAVLink_message):
    """COMPONENT_METADATA (397): where the component's general metadata file is."""

    id = 397
    msgname = "COMPONENT_METADATA"
    fieldnames = ["time_boot_ms", "file_crc", "uri"]
    ordered_fieldnames = fieldnames
    fieldtypes = ["uint32_t", "uint32_t", "char"]
    fielddisplays_by_name: dict[str, str] = {}
    fieldenums_by_name: dict[str, str] = {}
    fieldunits_by_name: dict[str, str] = {}
    native_format = bytearray(b"<IIc")
    orders = [0, 1, 2]
    lengths = [1, 1, 1]
    array_lengths = [0, 0, 100]
    crc_extra = 182
    unpacker = struct.Struct("<II100s")
    instance_field = None
    instance_offset = -1

    def __init__(self, time_boot_ms: int, file_crc: int, uri: bytes | str) -> None:
        mav2.MAVLink_message.__init__(self, self.id, self.msgname)
        self._fieldnames = self.fieldnames
        self._instance_field = self.instance_field
        self._instance_offset = self.instance_offset
        self.time_boot_ms, self.file_crc = time_boot_ms, file_crc
        self.uri = uri.encode() if isinstance(uri, str) else uri

    def pack(self, mav: mav2.MAVLink, force_mavlink1: bool = False) -> bytes:
        return self._pack(mav, self.crc_extra, self.unpacker.pack(
            self.time_boot_ms, self.file_crc, self.uri), force_mavlink1=force_mavlink1)


# Known to both v2 dialects a client may parse with (pymavlink's mavutil switches between them
# globally, e.g. to ardupilotmega for tlogs), so that nobody sees UNKNOWN_300.
for _cls in (MAVLinkProtocolVersionMessage, MAVLinkComponentMetadataMessage):
    for _dialect in (mav2, _apm2):
        _dialect.mavlink_map.setdefault(_cls.id, _cls)

MSG_ID_PROTOCOL_VERSION = MAVLinkProtocolVersionMessage.id
MSG_ID_COMPONENT_METADATA = MAVLinkComponentMetadataMessage.id
#: Where PX4 says its general component metadata is (the file is not there here).
COMPONENT_METADATA_URI = "mftp://etc/extras/component_general.json.xz"

#: Telemetry streams by schema name (``params/sitl.yaml`` ``streams:``) -> MAVLink message id.
STREAM_IDS = {
    "attitude": mav2.MAVLINK_MSG_ID_ATTITUDE,
    "attitude_quaternion": mav2.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
    "local_position_ned": mav2.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    "attitude_target": mav2.MAVLINK_MSG_ID_ATTITUDE_TARGET,
    "servo_output_raw": mav2.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW,
    "sys_status": mav2.MAVLINK_MSG_ID_SYS_STATUS,
    "extended_sys_state": mav2.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
    "battery_status": mav2.MAVLINK_MSG_ID_BATTERY_STATUS,
    "highres_imu": mav2.MAVLINK_MSG_ID_HIGHRES_IMU,
    "odometry": mav2.MAVLINK_MSG_ID_ODOMETRY,
    "global_position_int": mav2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    "home_position": mav2.MAVLINK_MSG_ID_HOME_POSITION,
    "system_time": mav2.MAVLINK_MSG_ID_SYSTEM_TIME,
    "gps_raw_int": mav2.MAVLINK_MSG_ID_GPS_RAW_INT,
    "vfr_hud": mav2.MAVLINK_MSG_ID_VFR_HUD,
    "estimator_status": mav2.MAVLINK_MSG_ID_ESTIMATOR_STATUS,
    "altitude": mav2.MAVLINK_MSG_ID_ALTITUDE,
    "position_target_local_ned": mav2.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED,
}
MSG_ID_AUTOPILOT_VERSION = mav2.MAVLINK_MSG_ID_AUTOPILOT_VERSION
MSG_ID_HEARTBEAT = mav2.MAVLINK_MSG_ID_HEARTBEAT
MSG_ID_MISSION_CURRENT = mav2.MAVLINK_MSG_ID_MISSION_CURRENT
#: Ground truth (PX4's GROUND_TRUTH stream in simulation): off until a client asks for it.
MSG_ID_HIL_STATE_QUATERNION = mav2.MAVLINK_MSG_ID_HIL_STATE_QUATERNION


# ------------------------------------------------------------------------------ inbound types
class BadInputError(ValueError):
    """A message that is well-formed MAVLink but not acceptable; the text says why."""


@dataclass(frozen=True, slots=True)
class CommandIn:
    """COMMAND_LONG or COMMAND_INT (x, y as raw integers in params 5, 6 for COMMAND_INT)."""

    command: int
    params: tuple[float, float, float, float, float, float, float]
    target_component: int
    is_int: bool
    target_system: int = 1
    frame: int = 0


@dataclass(frozen=True, slots=True)
class SetpointIn:
    """A setpoint; ``frame`` (MAV_FRAME) says how a position setpoint is to be made local
    (:func:`smc_sitl.setpoints.resolve_local` / ``resolve_global``)."""

    setpoint: Setpoint
    frame: int = sps.FRAME_LOCAL_NED


@dataclass(frozen=True, slots=True)
class SetModeIn:
    """The legacy SET_MODE message (QGroundControl and MAVROS send it)."""

    base_mode: int
    custom_mode: int


@dataclass(frozen=True, slots=True)
class MissionIn:
    """A mission-protocol message: ``kind`` REQUEST_LIST, REQUEST_INT, REQUEST, COUNT, ITEM,
    ACK, CLEAR_ALL or SET_CURRENT; ``item`` for ITEM (float items made int)."""

    kind: str
    mission_type: int = 0
    seq: int = 0
    count: int = 0
    item: MissionItem | None = None


@dataclass(frozen=True, slots=True)
class FtpIn:
    payload: bytes


@dataclass(frozen=True, slots=True)
class ParamListIn:
    pass


@dataclass(frozen=True, slots=True)
class ParamReadIn:
    name: str
    index: int


@dataclass(frozen=True, slots=True)
class ParamSetIn:
    name: str
    value: float


@dataclass(frozen=True, slots=True)
class TimesyncIn:
    tc1: int
    ts1: int


@dataclass(frozen=True, slots=True)
class GuidedStopIn:
    """A guided-mode target ArduCopter refuses and answers by stopping (``mode_guided.init``:
    hold where it is); ``why`` says which rule."""

    why: str


@dataclass(frozen=True, slots=True)
class DataStreamIn:
    """REQUEST_DATA_STREAM (ArduPilot's stream groups): group id, rate (Hz), start/stop."""

    stream_id: int
    rate_hz: int
    start: bool


@dataclass(frozen=True, slots=True)
class PingIn:
    time_usec: int
    seq: int
    source_system: int
    source_component: int


Inbound = (CommandIn | SetpointIn | ParamListIn | ParamReadIn | ParamSetIn | TimesyncIn | PingIn
           | SetModeIn | MissionIn | FtpIn | DataStreamIn | GuidedStopIn)


# ------------------------------------------------------------------------------------ decode
def _finite(*vals: float) -> None:
    if not all(math.isfinite(v) for v in vals):
        raise BadInputError("non-finite setpoint field")


def _masked(values: tuple[float, float, float], mask: int, bits: tuple[int, int, int]) -> (
        tuple[float, float, float]):
    _finite(*(v for v, b in zip(values, bits, strict=True) if not mask & b))
    return tuple(NAN if mask & b else v for v, b in zip(values, bits, strict=True))  # type: ignore[return-value]


def _decode_actuator(m: Message) -> SetpointIn:
    if m.group_mlx != 0:
        raise BadInputError(f"actuator control group {m.group_mlx} not supported")
    r, p, y, t = m.controls[:4]
    _finite(r, p, y, t)
    if not (-1.0 <= r <= 1.0 and -1.0 <= p <= 1.0 and -1.0 <= y <= 1.0 and 0.0 <= t <= 1.0):
        raise BadInputError("actuator control out of range")
    return SetpointIn(ActuatorSetpoint((r, p, y, t)))


def _decode_attitude(m: Message) -> SetpointIn:
    mask = m.type_mask
    q_enu = None
    if not mask & 128:
        q = tuple(m.q)
        _finite(*q)
        n = math.sqrt(sum(c * c for c in q))
        if abs(n - 1.0) > 0.1:
            raise BadInputError("attitude quaternion not normalised")
        q_enu = frames.quat_ned_to_enu(frames.quat_normalise(q))  # type: ignore[arg-type]
    rates = _masked((m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate), mask, (1, 2, 4))
    thrust = NAN
    if not mask & 64:
        _finite(m.thrust)
        if not 0.0 <= m.thrust <= 1.0:
            raise BadInputError("thrust out of range")
        thrust = m.thrust
    if q_enu is None and all(r != r for r in rates):
        raise BadInputError("attitude target ignores both attitude and rates")
    return SetpointIn(AttitudeSetpoint(q_enu, frames.frd_to_flu(rates), thrust))


def _decode_position(m: Message, is_global: bool = False) -> SetpointIn:
    frame = m.coordinate_frame
    if frame not in (sps.GLOBAL_FRAMES if is_global else sps.LOCAL_FRAMES):
        raise BadInputError(f"position target frame {frame} not supported")
    mask = m.type_mask
    if is_global:
        raw = _masked((m.lat_int * 1e-7, m.lon_int * 1e-7, m.alt), mask, (1, 2, 4))
        pos = raw
    else:
        pos = _masked((m.x, m.y, m.z), mask, (1, 2, 4))
    vel = _masked((m.vx, m.vy, m.vz), mask, (8, 16, 32))
    acc = _masked((m.afx, m.afy, m.afz), mask, (64, 128, 256))
    if mask & 512:
        raise BadInputError("force setpoints not supported")
    yaw, yaw_rate = _masked((m.yaw, m.yaw_rate, 0.0), mask, (1024, 2048, 0))[:2]
    if all(v != v for v in pos + vel + acc):
        raise BadInputError("position target ignores position, velocity and acceleration")
    return SetpointIn(PositionSetpoint(
        pos if is_global else frames.ned_to_enu(pos), frames.ned_to_enu(vel),
        frames.ned_to_enu(acc), frames.yaw_ned_to_enu(yaw) if yaw == yaw else NAN,
        frames.yaw_rate_ned_to_enu(yaw_rate) if yaw_rate == yaw_rate else NAN), frame)


def _mission(m: Message, mid: int) -> MissionIn | None:
    mt = getattr(m, "mission_type", 0)
    if mid == mav2.MAVLINK_MSG_ID_MISSION_REQUEST_LIST:
        return MissionIn("REQUEST_LIST", mt)
    if mid == mav2.MAVLINK_MSG_ID_MISSION_REQUEST_INT:
        return MissionIn("REQUEST_INT", mt, m.seq)
    if mid == mav2.MAVLINK_MSG_ID_MISSION_REQUEST:
        return MissionIn("REQUEST", mt, m.seq)
    if mid == mav2.MAVLINK_MSG_ID_MISSION_COUNT:
        return MissionIn("COUNT", mt, count=m.count)
    if mid == mav2.MAVLINK_MSG_ID_MISSION_ITEM_INT:  # (z may be NaN: DO_ items have none)
        return MissionIn("ITEM", mt, m.seq, item=MissionItem(
            m.seq, m.frame, m.command, m.current, m.autocontinue, m.param1, m.param2,
            m.param3, m.param4, m.x, m.y, m.z, mt))
    if mid == mav2.MAVLINK_MSG_ID_MISSION_ITEM:
        return MissionIn("ITEM", mt, m.seq, item=item_from_float(
            m.seq, m.frame, m.command, m.current, m.autocontinue,
            (m.param1, m.param2, m.param3, m.param4), m.x, m.y, m.z, mt))
    if mid == mav2.MAVLINK_MSG_ID_MISSION_ACK:
        return MissionIn("ACK", mt)
    if mid == mav2.MAVLINK_MSG_ID_MISSION_CLEAR_ALL:
        return MissionIn("CLEAR_ALL", mt)
    if mid == mav2.MAVLINK_MSG_ID_MISSION_SET_CURRENT:
        return MissionIn("SET_CURRENT", 0, m.seq)
    return None


_MISSION_IDS = frozenset({mav2.MAVLINK_MSG_ID_MISSION_REQUEST_LIST,
                          mav2.MAVLINK_MSG_ID_MISSION_REQUEST_INT,
                          mav2.MAVLINK_MSG_ID_MISSION_REQUEST, mav2.MAVLINK_MSG_ID_MISSION_COUNT,
                          mav2.MAVLINK_MSG_ID_MISSION_ITEM_INT,
                          mav2.MAVLINK_MSG_ID_MISSION_ITEM, mav2.MAVLINK_MSG_ID_MISSION_ACK,
                          mav2.MAVLINK_MSG_ID_MISSION_CLEAR_ALL,
                          mav2.MAVLINK_MSG_ID_MISSION_SET_CURRENT})


def target_system_of(m: Message) -> int | None:
    """The message's target system, None if it has none (broadcast by nature)."""
    return getattr(m, "target_system", None)


def decode(m: Message) -> Inbound | None:
    """A parsed message -> an inbound value; None for messages the SITL ignores."""
    mid = m.get_msgId()
    if mid == mav2.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET:
        return _decode_actuator(m)
    if mid == mav2.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET:
        return _decode_attitude(m)
    if mid == mav2.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED:
        return _decode_position(m)
    if mid == mav2.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT:
        return _decode_position(m, is_global=True)
    if mid == mav2.MAVLINK_MSG_ID_SET_MODE:
        return SetModeIn(m.base_mode, m.custom_mode)
    if mid in _MISSION_IDS:
        return _mission(m, mid)
    if mid == mav2.MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL:
        return FtpIn(bytes(m.payload))
    if mid == mav2.MAVLINK_MSG_ID_COMMAND_LONG:
        return CommandIn(m.command, (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6,
                                     m.param7), m.target_component, False, m.target_system)
    if mid == mav2.MAVLINK_MSG_ID_COMMAND_INT:
        return CommandIn(m.command, (m.param1, m.param2, m.param3, m.param4, float(m.x),
                                     float(m.y), m.z), m.target_component, True,
                         m.target_system, m.frame)
    if mid == mav2.MAVLINK_MSG_ID_PARAM_REQUEST_LIST:
        return ParamListIn()
    if mid == mav2.MAVLINK_MSG_ID_PARAM_REQUEST_READ:
        return ParamReadIn(_param_name(m.param_id), m.param_index)
    if mid == mav2.MAVLINK_MSG_ID_PARAM_SET:
        return ParamSetIn(_param_name(m.param_id), param_from_wire(m.param_value, m.param_type))
    if mid == mav2.MAVLINK_MSG_ID_TIMESYNC:
        return TimesyncIn(m.tc1, m.ts1)
    if mid == mav2.MAVLINK_MSG_ID_REQUEST_DATA_STREAM:
        return DataStreamIn(m.req_stream_id, m.req_message_rate, m.start_stop != 0)
    if mid == mav2.MAVLINK_MSG_ID_PING:
        return PingIn(m.time_usec, m.seq, m.get_srcSystem(), m.get_srcComponent())
    return None


def _decode_attitude_ardupilot(m: Message) -> SetpointIn | GuidedStopIn:
    """SET_ATTITUDE_TARGET as ArduCopter's ``handle_message_set_attitude_target`` takes it:
    thrust ignored (64), a quaternion off unit length by more than 1e-3, or some but not all
    three body rates ignored: stop (hold). All rates ignored = zero rates; a quaternion ignored
    (128) = a body-rate target. The thrust stays raw (0..1 climb-rate stick or -1..1 thrust
    per GUID_OPTIONS, the flight mode's business); NaN is the middle of its range, as
    ``constrain_float``."""
    mask = m.type_mask
    if mask & 64:
        return GuidedStopIn("thrust ignored")
    q_enu = None
    if not mask & 128:
        q = tuple(float(c) for c in m.q)
        n = math.sqrt(sum(c * c for c in q)) if all(math.isfinite(c) for c in q) else NAN
        if not abs(n - 1.0) <= 1e-3:
            return GuidedStopIn("attitude quaternion not unit length")
        q_enu = frames.quat_ned_to_enu(frames.quat_normalise(q))  # type: ignore[arg-type]
    ignored = mask & 7
    if ignored == 7:
        rates = (0.0, 0.0, 0.0)
    elif ignored == 0:
        rates = (m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate)
        if not all(math.isfinite(r) for r in rates):
            return GuidedStopIn("body rate not finite")
    else:
        return GuidedStopIn("body rates ill-defined")
    thrust = m.thrust if math.isfinite(m.thrust) else NAN
    return SetpointIn(AttitudeSetpoint(q_enu, frames.frd_to_flu(rates), thrust))


def decode_ardupilot(m: Message) -> Inbound | None:
    """:func:`decode` with ArduCopter's rules for the guided targets: SET_ATTITUDE_TARGET as
    :func:`_decode_attitude_ardupilot`, a position target it cannot use (bad frame, force,
    nothing to follow, not finite) is a stop (``mode_guided.init(true)``), actuator controls
    are not an ArduCopter input (ignored), PARAM_SET's value is the number itself (a C cast
    for integer types, not PX4's bytewise encoding)."""
    mid = m.get_msgId()
    if mid == mav2.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET:
        return _decode_attitude_ardupilot(m)
    if mid == mav2.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET:
        return None
    if mid == mav2.MAVLINK_MSG_ID_PARAM_SET:  # the value is a float, cast (GCS_Param.cpp)
        return ParamSetIn(_param_name(m.param_id), m.param_value)
    if mid in (mav2.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED,
               mav2.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT):
        try:
            return decode(m)
        except BadInputError as exc:
            return GuidedStopIn(str(exc))
    return decode(m)


def _param_name(raw: str | bytes) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", errors="replace")
    return raw.rstrip("\x00")


# ------------------------------------------------------------------------------------ params
def param_to_wire(value: float | int, is_int: bool) -> tuple[float, int]:
    """(param_value, param_type): INT32 values travel bytewise in the float, as PX4 sends them."""
    if is_int:
        return struct.unpack("<f", struct.pack("<i", int(value)))[0], PARAM_TYPE_INT32
    return float(value), PARAM_TYPE_REAL32


def param_from_wire(value: float, param_type: int) -> float:
    """The number a PARAM_SET carries; INT-typed values are read bytewise (PX4 convention)."""
    if param_type in (mav2.MAV_PARAM_TYPE_INT32, mav2.MAV_PARAM_TYPE_UINT32,
                      mav2.MAV_PARAM_TYPE_INT16, mav2.MAV_PARAM_TYPE_UINT16,
                      mav2.MAV_PARAM_TYPE_INT8, mav2.MAV_PARAM_TYPE_UINT8):
        fmt = "<I" if param_type == mav2.MAV_PARAM_TYPE_UINT32 else "<i"
        try:
            return float(struct.unpack(fmt, struct.pack("<f", value))[0])
        except (OverflowError, struct.error):
            return NAN
    return value


# ------------------------------------------------------------------------------------ encode
def encode_heartbeat(base_mode: int, custom_mode: int, system_status: int,
                     autopilot: int = MAV_AUTOPILOT_PX4) -> Message:
    """HEARTBEAT of a quadrotor (MAVLink 2: mavlink_version 3)."""
    return mav2.MAVLink_heartbeat_message(MAV_TYPE_QUADROTOR, autopilot, base_mode,
                                          custom_mode, system_status, 3)


def encode_command_ack(command: int, result: int, target_system: int,
                       target_component: int) -> Message:
    return mav2.MAVLink_command_ack_message(command, result, 0, 0, target_system,
                                            target_component)


def encode_statustext(severity: int, text: str, text_id: int = 0) -> list[Message]:
    """STATUSTEXT: one message (id 0) for up to 50 characters; a longer text in chunks of 50
    sharing ``text_id`` (1..65535) with chunk_seq 0, 1, ..., the last one shorter than 50 (an
    empty one if the text fills the chunks), as MAVLink's STATUSTEXT and PX4's mavlink_log
    send it."""
    raw = text.encode("ascii", "replace")
    if len(raw) <= 50:
        return [mav2.MAVLink_statustext_message(severity, raw, 0, 0)]
    tid = (text_id - 1) % 65535 + 1
    chunks = [raw[i:i + 50] for i in range(0, len(raw), 50)]
    if len(chunks[-1]) == 50:
        chunks.append(b"")
    return [mav2.MAVLink_statustext_message(severity, c, tid, i) for i, c in enumerate(chunks)]


def encode_param_value(name: str, value: float | int, is_int: bool, count: int,
                       index: int) -> Message:
    wire, ptype = param_to_wire(value, is_int)
    return mav2.MAVLink_param_value_message(name.encode("ascii"), wire, ptype, count, index)


def encode_param_value_cast(name: str, value: float, param_type: int, count: int,
                            index: int) -> Message:
    """PARAM_VALUE as ArduPilot sends it: the value as a float (C cast, not bytewise) with the
    declared MAV_PARAM_TYPE (``GCS_Param.cpp``)."""
    return mav2.MAVLink_param_value_message(name.encode("ascii"), float(value), param_type,
                                            count, index)


def encode_gps_global_origin(lat_deg: float, lon_deg: float, alt_m: float,
                             time_usec: int) -> Message:
    """GPS_GLOBAL_ORIGIN: the EKF origin (degE7, mm AMSL)."""
    return mav2.MAVLink_gps_global_origin_message(int(round(lat_deg * 1e7)),
                                                  int(round(lon_deg * 1e7)),
                                                  int(round(alt_m * 1000)), time_usec)


def encode_message_interval(message_id: int, interval_us: int) -> Message:
    return mav2.MAVLink_message_interval_message(message_id, interval_us)


def encode_autopilot_version(uid: int, capabilities: int, flight_sw_version: int,
                             custom_version: bytes = b"") -> Message:
    """AUTOPILOT_VERSION: the personality's capabilities and version (PX4 and ArduPilot: major
    << 24 | minor << 16 | patch << 8 | FIRMWARE_VERSION_TYPE); ``custom_version`` the first 8
    characters of the git hash (ArduPilot's flight_custom_version)."""
    custom = list(custom_version[:8].ljust(8, b"\0"))
    return mav2.MAVLink_autopilot_version_message(
        capabilities, flight_sw_version, flight_sw_version, 0, 0, custom, [0] * 8, [0] * 8,
        0, 0, uid)


def encode_protocol_version() -> Message:
    """PROTOCOL_VERSION as PX4 answers it: MAVLink 2 (200), accepts 1 and 2."""
    return MAVLinkProtocolVersionMessage(200, 100, 200)


def encode_component_metadata(time_boot_ms: int) -> Message:
    return MAVLinkComponentMetadataMessage(time_boot_ms, 0, COMPONENT_METADATA_URI)


def encode_ftp(payload: list[int], target_system: int) -> Message:
    return mav2.MAVLink_file_transfer_protocol_message(0, target_system, 0, payload)


def encode_mission(r: Reply, target_system: int, target_component: int) -> Message:
    """One mission-protocol reply."""
    if r.kind == "COUNT":
        return mav2.MAVLink_mission_count_message(target_system, target_component, r.count,
                                                  r.mission_type)
    if r.kind == "REQUEST_INT":
        return mav2.MAVLink_mission_request_int_message(target_system, target_component, r.seq,
                                                        r.mission_type)
    if r.kind == "ACK":
        return mav2.MAVLink_mission_ack_message(target_system, target_component, r.result,
                                                r.mission_type)
    if r.kind == "CURRENT":
        return mav2.MAVLink_mission_current_message(r.seq, r.count)
    i = r.item
    assert i is not None
    if r.kind == "ITEM_INT":
        return mav2.MAVLink_mission_item_int_message(
            target_system, target_component, i.seq, i.frame, i.command, i.current,
            i.autocontinue, i.param1, i.param2, i.param3, i.param4, i.x, i.y, i.z,
            i.mission_type)
    glob = i.frame in (0, 3, 5, 6, 10, 11)
    return mav2.MAVLink_mission_item_message(
        target_system, target_component, i.seq, i.frame, i.command, i.current, i.autocontinue,
        i.param1, i.param2, i.param3, i.param4, i.x * 1e-7 if glob else float(i.x),
        i.y * 1e-7 if glob else float(i.y), i.z, i.mission_type)


def encode_mission_current(seq: int, total: int, state: int) -> Message:
    return mav2.MAVLink_mission_current_message(seq, total, state, 0)


def encode_mission_item_reached(seq: int) -> Message:
    return mav2.MAVLink_mission_item_reached_message(seq)


def encode_timesync(tc1: int, ts1: int) -> Message:
    return mav2.MAVLink_timesync_message(tc1, ts1)


def encode_ping(time_usec: int, seq: int, target_system: int, target_component: int) -> Message:
    return mav2.MAVLink_ping_message(time_usec, seq, target_system, target_component)


def _ms(t: Telemetry) -> int:
    return (t.time_boot_us // 1000) & 0xFFFFFFFF


def _attitude(t: Telemetry) -> Message:
    r, p, y = t.euler_ned_rad
    return mav2.MAVLink_attitude_message(_ms(t), r, p, y, *t.rates_frd_rad_s)


def _attitude_quaternion(t: Telemetry) -> Message:
    return mav2.MAVLink_attitude_quaternion_message(_ms(t), *t.q_ned_frd, *t.rates_frd_rad_s,
                                                    [0.0, 0.0, 0.0, 0.0])


def _local_position_ned(t: Telemetry) -> Message:
    return mav2.MAVLink_local_position_ned_message(_ms(t), *t.pos_ned_m, *t.vel_ned_m_s)


def _attitude_target(t: Telemetry) -> Message:
    return mav2.MAVLink_attitude_target_message(_ms(t), 0, t.target_q_ned_frd,
                                                *t.target_rates_frd_rad_s, t.target_thrust)


def _servo_output_raw(t: Telemetry) -> Message:
    pwm = [int(1000 + 1000 * o) for o in t.motor_outputs]
    return mav2.MAVLink_servo_output_raw_message(t.time_boot_us & 0xFFFFFFFF, 0, *pwm,
                                                 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)


_SENSORS = (mav2.MAV_SYS_STATUS_SENSOR_3D_GYRO | mav2.MAV_SYS_STATUS_SENSOR_3D_ACCEL
            | mav2.MAV_SYS_STATUS_SENSOR_3D_MAG | mav2.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
            | mav2.MAV_SYS_STATUS_SENSOR_GPS | mav2.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
            | mav2.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
            | mav2.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
            | mav2.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
            | mav2.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | mav2.MAV_SYS_STATUS_SENSOR_BATTERY
            | mav2.MAV_SYS_STATUS_AHRS)


def _sys_status(t: Telemetry) -> Message:
    pre = mav2.MAV_SYS_STATUS_PREARM_CHECK
    health = (_SENSORS & ~t.sensors_unhealthy) | (pre if t.prearm_ok else 0)
    return mav2.MAVLink_sys_status_message(
        _SENSORS | pre, _SENSORS | pre, health, 0,
        int(t.battery_v * 1000), int(t.battery_a * 100),
        t.battery_remaining_pct, 0, min(t.rx_errors, 0xFFFF), 0, 0, 0, 0, 0, 0, 0)


def _extended_sys_state(t: Telemetry) -> Message:
    return mav2.MAVLink_extended_sys_state_message(mav2.MAV_VTOL_STATE_UNDEFINED, t.landed_state)


def _battery_status(t: Telemetry) -> Message:
    cells = [int(t.battery_v * 1000 / 3)] * 3 + [0xFFFF] * 7
    return mav2.MAVLink_battery_status_message(
        0, mav2.MAV_BATTERY_FUNCTION_ALL, mav2.MAV_BATTERY_TYPE_LIPO, 2500, cells,
        int(t.battery_a * 100), int(t.battery_consumed_mah), -1, t.battery_remaining_pct, 0,
        t.battery_charge_state, [0, 0, 0, 0], 0, 0)


def _highres_imu(t: Telemetry) -> Message:
    return mav2.MAVLink_highres_imu_message(t.time_boot_us, *t.accel_frd_m_s2,
                                            *t.rates_frd_rad_s, 0.21, 0.0, 0.43, 1013.25, 0.0,
                                            t.alt_amsl_m, 25.0, 0x1FFF, 0)


_NAN_COV = [NAN] + [0.0] * 20


def _odometry(t: Telemetry) -> Message:
    return mav2.MAVLink_odometry_message(
        t.time_boot_us, mav2.MAV_FRAME_LOCAL_NED, mav2.MAV_FRAME_BODY_FRD, *t.pos_ned_m,
        t.q_ned_frd, *_body_velocity(t), *t.rates_frd_rad_s, _NAN_COV, _NAN_COV, 0,
        mav2.MAV_ESTIMATOR_TYPE_NAIVE, 100)


def _body_velocity(t: Telemetry) -> frames.Vec3:
    return frames.quat_rotate(frames.quat_conj(t.q_ned_frd), t.vel_ned_m_s)


def _global_position_int(t: Telemetry) -> Message:
    hdg = int(round(math.degrees(t.euler_ned_rad[2]) * 100)) % 36000
    vn, ve, vd = t.vel_ned_m_s
    return mav2.MAVLink_global_position_int_message(
        _ms(t), int(round(t.lat_deg * 1e7)), int(round(t.lon_deg * 1e7)),
        int(round(t.alt_amsl_m * 1000)), int(round(t.relative_alt_m * 1000)),
        int(round(vn * 100)), int(round(ve * 100)), int(round(vd * 100)), hdg)


def _home_position(t: Telemetry) -> Message:
    lat, lon, alt, x, y, z = t.home_position
    return mav2.MAVLink_home_position_message(
        int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000)), x, y, z,
        [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0,
        t.time_boot_us)


def _system_time(t: Telemetry) -> Message:
    return mav2.MAVLink_system_time_message(int(time.time() * 1e6),
                                            (t.now_us // 1000) & 0xFFFFFFFF)


def _gps_raw_int(t: Telemetry) -> Message:
    """A 3D fix with 10 satellites (PX4 SITL's simulated GPS), at the estimate's position."""
    vn, ve, _vd = t.vel_ned_m_s
    gs = math.hypot(vn, ve)
    cog = int(round(math.degrees(math.atan2(ve, vn)) * 100)) % 36000 if gs > 0.1 else 65535
    return mav2.MAVLink_gps_raw_int_message(
        t.time_boot_us, mav2.GPS_FIX_TYPE_3D_FIX, int(round(t.lat_deg * 1e7)),
        int(round(t.lon_deg * 1e7)), int(round(t.alt_amsl_m * 1000)), 70, 100,
        int(round(gs * 100)), cog, 10, int(round(t.alt_amsl_m * 1000)), 400, 600, 200, 0, 0)


def _vfr_hud(t: Telemetry) -> Message:
    vn, ve, vd = t.vel_ned_m_s
    gs = math.hypot(vn, ve)
    hdg = int(round(math.degrees(t.euler_ned_rad[2]))) % 360
    return mav2.MAVLink_vfr_hud_message(gs, gs, hdg, int(round(100 * t.target_thrust)),
                                        t.alt_amsl_m, -vd)


#: ESTIMATOR_STATUS flags of a healthy EKF2 with GPS (attitude, velocities, positions, and the
#: predicted ones).
_EKF_FLAGS = 1 | 2 | 4 | 8 | 16 | 32 | 256 | 512


def _estimator_status(t: Telemetry) -> Message:
    return mav2.MAVLink_estimator_status_message(t.time_boot_us, _EKF_FLAGS, 0.1, 0.1, 0.1,
                                                 0.1, 0.0, 0.0, 0.5, 0.8)


def _altitude(t: Telemetry) -> Message:
    rel, local = t.relative_alt_m, -t.pos_ned_m[2]
    return mav2.MAVLink_altitude_message(t.time_boot_us, t.alt_amsl_m, t.alt_amsl_m, local,
                                         rel, rel, NAN)


def _position_target_local_ned(t: Telemetry) -> Message:
    """What the position loop aims at (type_mask: the free components), NED."""
    pt = t.pos_target
    if pt is None:
        return mav2.MAVLink_position_target_local_ned_message(
            _ms(t), mav2.MAV_FRAME_LOCAL_NED, 0xFFF, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)
    pos = frames.enu_to_ned(pt.pos_enu_m)
    vel = frames.enu_to_ned(pt.vel_enu_m_s)
    acc = frames.enu_to_ned(pt.acc_enu_m_s2)
    mask = 0
    for bits, vals in (((1, 2, 4), pos), ((8, 16, 32), vel), ((64, 128, 256), acc)):
        for b, v in zip(bits, vals, strict=True):
            if v != v:
                mask |= b
    yaw = frames.yaw_enu_to_ned(pt.yaw_enu_rad)
    rate = pt.yaw_rate_enu_rad_s
    if rate != rate:
        mask |= 2048
        rate = 0.0
    else:
        rate = -rate

    def z(v: float) -> float:
        return v if v == v else 0.0

    return mav2.MAVLink_position_target_local_ned_message(
        _ms(t), mav2.MAV_FRAME_LOCAL_NED, mask, *map(z, pos), *map(z, vel), *map(z, acc),
        yaw, rate)


STANDARD_GRAVITY = 9.80665  # the unit of MAVLink's mG


def _int16(v: float) -> int:
    return max(-32768, min(32767, int(round(v))))


def _hil_state_quaternion(t: Telemetry) -> Message:
    """HIL_STATE_QUATERNION of a true state (pymavlink's units: q NED->FRD w x y z, rad/s FRD,
    degE7, alt mm AMSL, NED velocity cm/s, airspeed cm/s, NED kinematic acceleration mG, as PX4's
    GROUND_TRUTH stream fills them)."""
    q = t.q_ned_frd
    vn, ve, vd = t.vel_ned_m_s
    wn, we, wd = t.wind_ned_m_s
    air = min(65535, int(round(100.0 * math.sqrt((vn - wn) ** 2 + (ve - we) ** 2
                                                 + (vd - wd) ** 2))))
    an, ae, ad = frames.quat_rotate(q, t.accel_frd_m_s2)  # specific force, NED
    k = 1000.0 / STANDARD_GRAVITY
    return mav2.MAVLink_hil_state_quaternion_message(
        t.time_boot_us, list(q), *t.rates_frd_rad_s, int(round(t.lat_deg * 1e7)),
        int(round(t.lon_deg * 1e7)), int(round(t.alt_amsl_m * 1000)), _int16(vn * 100),
        _int16(ve * 100), _int16(vd * 100), air, air, _int16(an * k), _int16(ae * k),
        _int16((ad + STANDARD_GRAVITY) * k))


#: Message id -> encoder, for the streams and REQUEST_MESSAGE.
ENCODERS: dict[int, Callable[[Telemetry], Message]] = {
    STREAM_IDS["attitude"]: _attitude,
    STREAM_IDS["attitude_quaternion"]: _attitude_quaternion,
    STREAM_IDS["local_position_ned"]: _local_position_ned,
    STREAM_IDS["attitude_target"]: _attitude_target,
    STREAM_IDS["servo_output_raw"]: _servo_output_raw,
    STREAM_IDS["sys_status"]: _sys_status,
    STREAM_IDS["extended_sys_state"]: _extended_sys_state,
    STREAM_IDS["battery_status"]: _battery_status,
    STREAM_IDS["highres_imu"]: _highres_imu,
    STREAM_IDS["odometry"]: _odometry,
    STREAM_IDS["global_position_int"]: _global_position_int,
    STREAM_IDS["home_position"]: _home_position,
    STREAM_IDS["system_time"]: _system_time,
    STREAM_IDS["gps_raw_int"]: _gps_raw_int,
    STREAM_IDS["vfr_hud"]: _vfr_hud,
    STREAM_IDS["estimator_status"]: _estimator_status,
    STREAM_IDS["altitude"]: _altitude,
    STREAM_IDS["position_target_local_ned"]: _position_target_local_ned,
}

#: Messages of the true state (the server gives them the truth, never the estimate).
TRUTH_ENCODERS: dict[int, Callable[[Telemetry], Message]] = {
    MSG_ID_HIL_STATE_QUATERNION: _hil_state_quaternion,
}


# -------------------------------------------------------------------------------------- link
@dataclass
class RxStats:
    """Datagrams and messages dropped on one link, by reason; ``mavlink1``: MAVLink 1 frames
    read."""

    not_mavlink: int = 0
    mavlink1: int = 0
    unknown_id: int = 0
    bad_signature: int = 0
    truncated: int = 0

    @property
    def total(self) -> int:
        """Dropped (MAVLink 1 frames are counted in ``mavlink1`` but read, not dropped)."""
        return self.not_mavlink + self.unknown_id + self.bad_signature + self.truncated


def _signing_timestamp() -> int:
    """MAVLink signing time: 10 us units since 2015-01-01."""
    return int((time.time() - 1420070400) * 100000)



def _endpoint(system_id: int, component_id: int, signing_key: bytes | None,
              link_id: int) -> mav2.MAVLink:
    """The MAVLink 2 codec of one link: robust parsing; with a key, signed output and only
    unsigned messages outside ``SIGNED_ONLY`` accepted."""
    mav = mav2.MAVLink(None, system_id, component_id)
    mav.robust_parsing = True
    if signing_key is not None:
        s = mav.signing
        s.secret_key = signing_key
        s.sign_outgoing = True
        s.link_id = link_id
        s.timestamp = _signing_timestamp()
        s.allow_unsigned_callback = lambda _mav, msg_id: msg_id not in SIGNED_ONLY
    return mav

class Link:
    """One UDP MAVLink 2 endpoint of the SITL."""

    MAX_DATAGRAMS_PER_POLL = 256
    #: Frames queued in one step go out together up to this size (Ethernet MTU minus headers).
    MAX_DATAGRAM = 1400

    def __init__(self, name: str, bind: tuple[str, int], remote: tuple[str, int],
                 system_id: int, component_id: int, signing_key: bytes | None = None,
                 link_id: int = 0) -> None:
        self.name = name
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(bind)
        self.sock.setblocking(False)
        if sys.platform.startswith("linux"):
            # report ICMP port unreachable on this unconnected socket: how a partner whose
            # process died is seen at once (Linux queues these errors only when asked)
            try:
                self.sock.setsockopt(socket.IPPROTO_IP, IP_RECVERR, 1)
            except OSError:
                pass
        self.peer = remote
        #: PX4 keeps the first partner that spoke to the link (``mavlink_receiver``).
        self.partner_set = False
        #: The partner's socket is gone (ICMP port unreachable came back for what we sent).
        self.peer_gone = False
        #: Wall time (monotonic) of the last valid MAVLink datagram from the partner.
        self.last_rx_s = -math.inf
        self.mav = _endpoint(system_id, component_id, signing_key, link_id)
        self.stats = RxStats()
        self._out = bytearray()

    @property
    def port(self) -> int:
        return int(self.sock.getsockname()[1])

    def fileno(self) -> int:
        return self.sock.fileno()

    def close(self) -> None:
        self.sock.close()

    def send(self, msg: Message) -> None:
        """Queue ``msg``; :meth:`flush` sends what is queued as one datagram (as PX4 does)."""
        buf = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        if len(self._out) + len(buf) > self.MAX_DATAGRAM:
            self.flush()
        self._out += buf

    def lose(self) -> None:
        """A message the (simulated) link loses: it takes a sequence number, as one lost in
        transit does, so the receiver sees the gap."""
        self.mav.seq = (self.mav.seq + 1) % 256

    def flush(self) -> None:
        if not self._out:
            return
        try:
            self.sock.sendto(self._out, self.peer)
        except ConnectionRefusedError:
            self._refused()  # an earlier datagram found no one there
        except OSError:
            pass  # buffer full: UDP drops, as PX4's
        self._out = bytearray()

    def _refused(self) -> None:
        """ICMP port unreachable came back: the partner (once there is one) is gone. The
        socket's error queue is emptied (its entries count against the receive buffer)."""
        self.peer_gone = self.partner_set
        for _ in range(1024):
            try:
                self.sock.recvmsg(512, 512, socket.MSG_ERRQUEUE)
            except OSError:
                break

    def poll(self, until: float | None = None) -> list[Message]:
        """Parse pending datagrams (at most MAX_DATAGRAMS_PER_POLL, and, past the first few,
        none after ``perf_counter() > until``: a flood cannot hold up the steps); bad frames
        are counted in :attr:`stats` and dropped."""
        out: list[Message] = []
        for i in range(self.MAX_DATAGRAMS_PER_POLL):
            if until is not None and i and i % 8 == 0 and time.perf_counter() > until:
                break
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except ConnectionRefusedError:  # reported for an earlier send: nobody there
                self._refused()
                continue
            except OSError:
                continue
            good = self._parse(data, out)
            if good:
                if not self.partner_set:
                    self.peer, self.partner_set = addr, True
                if addr == self.peer:
                    self.peer_gone = False
                    self.last_rx_s = time.monotonic()
        return out

    def _parse(self, data: bytes, out: list[Message]) -> bool:
        mav = self.mav
        good = False
        try:
            msgs = mav.parse_buffer(data) or []
        except Exception:  # noqa: BLE001 - pymavlink may raise anything on hostile bytes
            msgs = []
            self.stats.not_mavlink += 1
        for m in msgs:
            if isinstance(m, mav2.MAVLink_bad_data):
                if "signature" in str(getattr(m, "reason", "")):
                    self.stats.bad_signature += 1
                else:
                    self.stats.not_mavlink += 1
            elif isinstance(m, mav2.MAVLink_unknown):
                self.stats.unknown_id += 1
            else:
                if m._msgbuf[0] != mav2.PROTOCOL_MARKER_V2:
                    self.stats.mavlink1 += 1  # read, as PX4 reads MAVLink 1; counted
                out.append(m)
                good = True
        if mav.buf_len() > 0:  # a datagram carries whole frames: the rest is a truncated one
            self.stats.truncated += 1
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = mav2.HEADER_LEN_V1 + 2
        mav.have_prefix_error = False
        return good


class TcpLink(Link):
    """A MAVLink TCP server, as ArduPilot SITL's SERIAL0 (``tcp:5760``): it listens, takes one
    client at a time (a new one once the last has gone), reads the byte stream with one
    parser and writes without blocking (what the client does not take is dropped beyond
    :attr:`MAX_BACKLOG`, as a full UART buffer drops). ``peer_gone`` is set when the client
    closes its end; :attr:`port` is the listening port (``--tcp 0`` = any free one)."""

    MAX_BACKLOG = 1 << 20

    def __init__(self, name: str, bind: tuple[str, int], system_id: int, component_id: int,
                 signing_key: bytes | None = None, link_id: int = 0) -> None:
        self.name = name
        self.server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.server.bind(bind)
        self.server.listen(1)
        self.server.setblocking(False)
        self.client: socket.socket | None = None
        self.sock = self.server
        self.peer: tuple[str, int] = ("", 0)
        self.partner_set = False
        self.peer_gone = False
        self.last_rx_s = -math.inf
        self.mav = _endpoint(system_id, component_id, signing_key, link_id)
        self.stats = RxStats()
        self._out = bytearray()
        self._backlog = bytearray()

    @property
    def port(self) -> int:
        return int(self.server.getsockname()[1])

    def fileno(self) -> int:
        return (self.client or self.server).fileno()

    def close(self) -> None:
        self._drop_client()
        self.server.close()

    def _drop_client(self) -> None:
        if self.client is not None:
            try:
                self.client.close()
            except OSError:
                pass
            self.client = None
            self.peer_gone = self.partner_set
            self._backlog = bytearray()
            self.mav.buf = bytearray()
            self.mav.buf_index = 0

    def _accept(self) -> bool:
        try:
            conn, addr = self.server.accept()
        except (BlockingIOError, InterruptedError, OSError):
            return False
        conn.setblocking(False)
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.client, self.peer = conn, addr
        self.partner_set, self.peer_gone = True, False
        return True

    def flush(self) -> None:
        if self.client is None:
            if not self._accept():
                self._out = bytearray()
                return
        self._backlog += self._out
        self._out = bytearray()
        if len(self._backlog) > self.MAX_BACKLOG:
            self._backlog = self._backlog[-self.MAX_BACKLOG:]
        try:
            n = self.client.send(self._backlog) if self.client is not None else 0
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            self._drop_client()
            return
        del self._backlog[:n]

    def poll(self, until: float | None = None) -> list[Message]:
        out: list[Message] = []
        if self.client is None and not self._accept():
            return out
        for i in range(self.MAX_DATAGRAMS_PER_POLL):
            if until is not None and i and i % 8 == 0 and time.perf_counter() > until:
                break
            try:
                data = self.client.recv(65536) if self.client is not None else b""
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                data = b""
            if not data:
                self._drop_client()
                break
            if self._parse_stream(data, out):
                self.last_rx_s = time.monotonic()
        return out

    def _parse_stream(self, data: bytes, out: list[Message]) -> bool:
        """Parse a chunk of the byte stream (frames may span chunks: the parser keeps the
        rest); bad frames are counted and skipped."""
        good = False
        try:
            msgs = self.mav.parse_buffer(data) or []
        except Exception:  # noqa: BLE001 - pymavlink may raise anything on hostile bytes
            msgs = []
            self.stats.not_mavlink += 1
        for m in msgs:
            if isinstance(m, mav2.MAVLink_bad_data):
                if "signature" in str(getattr(m, "reason", "")):
                    self.stats.bad_signature += 1
                else:
                    self.stats.not_mavlink += 1
            elif isinstance(m, mav2.MAVLink_unknown):
                self.stats.unknown_id += 1
            else:
                if m._msgbuf[0] != mav2.PROTOCOL_MARKER_V2:
                    self.stats.mavlink1 += 1
                out.append(m)
                good = True
        return good
