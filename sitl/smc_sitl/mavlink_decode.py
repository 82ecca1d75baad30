"""Inbound translation: :func:`decode` (PX4's rules) and :func:`decode_ardupilot` (ArduCopter's)
turn a parsed message into a typed inbound value (setpoints in ENU/FLU via
:mod:`smc_offboard.core.frames`) or raise :class:`~smc_sitl.mavlink_inbound.BadInputError`."""

from __future__ import annotations

import math

from smc_offboard.core import frames
from smc_sitl import setpoints as sps
from smc_sitl.mavlink_dialect import Message, mav2
from smc_sitl.mavlink_inbound import (
    BadInputError,
    CommandIn,
    DataStreamIn,
    FtpIn,
    GuidedStopIn,
    Inbound,
    MissionIn,
    ParamListIn,
    ParamReadIn,
    ParamSetIn,
    PingIn,
    SetModeIn,
    SetpointIn,
    TimesyncIn,
)
from smc_sitl.mavlink_params import param_from_wire, param_name
from smc_sitl.mission import MissionItem, item_from_float
from smc_sitl.setpoints import ActuatorSetpoint, AttitudeSetpoint, PositionSetpoint

NAN = math.nan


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
        return ParamReadIn(param_name(m.param_id), m.param_index)
    if mid == mav2.MAVLINK_MSG_ID_PARAM_SET:
        return ParamSetIn(param_name(m.param_id), param_from_wire(m.param_value, m.param_type))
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
        return ParamSetIn(param_name(m.param_id), m.param_value)
    if mid in (mav2.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED,
               mav2.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT):
        try:
            return decode(m)
        except BadInputError as exc:
            return GuidedStopIn(str(exc))
    return decode(m)
