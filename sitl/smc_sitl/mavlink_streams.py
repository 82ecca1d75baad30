"""Telemetry streams: one encoder per streamed message, from a
:class:`~smc_sitl.telemetry.Telemetry` (the estimate; the truth for :data:`TRUTH_ENCODERS`) to a
message object, and the stream names of ``params/sitl.yaml`` mapped to message ids."""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from smc_offboard.autopilots.ardupilot_motors import output_to_pwm
from smc_offboard.core import frames
from smc_sitl.mavlink_dialect import Message, mav2
from smc_sitl.telemetry import Telemetry

NAN = math.nan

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
    "actuator_control_target": mav2.MAVLINK_MSG_ID_ACTUATOR_CONTROL_TARGET,
}
#: Ground truth (PX4's GROUND_TRUTH stream in simulation): off until a client asks for it.
MSG_ID_HIL_STATE_QUATERNION = mav2.MAVLINK_MSG_ID_HIL_STATE_QUATERNION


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
    """The motor outputs (0..1) as PWM over 1000..2000 us (PX4's PWM_MAIN_MIN / MAX, ArduPilot
    SITL's MOT_PWM_MIN / MAX: ``output_to_pwm``), stamped now: outputs are written, not
    sampled with the estimate."""
    pwm = [output_to_pwm(o) for o in t.motor_outputs]
    return mav2.MAVLink_servo_output_raw_message(t.now_us & 0xFFFFFFFF, 0, *pwm,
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


def _actuator_control_target(t: Telemetry) -> Message:
    """ACTUATOR_CONTROL_TARGET group 0 as PX4 1.13's stream fills it from actuator_controls_0:
    roll, pitch, yaw (FRD, -1..1), throttle (0..1), the other four 0."""
    return mav2.MAVLink_actuator_control_target_message(t.time_boot_us, 0,
                                                        [*t.command, 0.0, 0.0, 0.0, 0.0])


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
    STREAM_IDS["actuator_control_target"]: _actuator_control_target,
}

#: Messages of the true state (the server gives them the truth, never the estimate).
TRUTH_ENCODERS: dict[int, Callable[[Telemetry], Message]] = {
    MSG_ID_HIL_STATE_QUATERNION: _hil_state_quaternion,
}
