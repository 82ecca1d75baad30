"""The ArduCopter personality's GUIDED take-off as ArduCopter's: position targets while landed
are not flown (``ModeGuided::posvelaccel_control_run``: ``is_disarmed_or_landed()`` ->
``make_safe_ground_handling``), MAV_CMD_NAV_TAKEOFF in GUIDED, armed, climbs to param7 above
home (``Mode::do_user_takeoff``), after which SET_POSITION_TARGET_LOCAL_NED with position,
velocity, acceleration and yaw (type_mask 2048, only the yaw rate ignored:
``handle_message_set_position_target_local_ned`` -> ``set_destination_posvelaccel``) is flown."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("MAVLINK20", "1")
from test_sitl_ardupilot import GUIDED, Ap, ap, fast_params, mav  # noqa: E402, F401

pytestmark = pytest.mark.loopback

#: position + velocity + acceleration + yaw; only YAW_RATE_IGNORE (2048)
POS_VEL_ACC_YAW = 2048


def _target(x: float, z_ned: float):  # noqa: ANN202
    return mav.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, mav.MAV_FRAME_LOCAL_NED, POS_VEL_ACC_YAW, x, 0.0, z_ned, 0.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 0.0, 0.0)


def test_position_targets_do_not_lift_a_landed_arducopter_nav_takeoff_does(ap: Ap) -> None:  # noqa: F811, E501
    assert ap.wait_text("EKF3 IMU0 is using GPS", 10.0)
    assert ap.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 32, 50_000) == 0
    assert ap.mode(GUIDED) == 0 and ap.arm() == 0
    first = ap.recv("LOCAL_POSITION_NED", 5.0)
    assert first is not None
    last = first
    while last.time_boot_ms - first.time_boot_ms < 5000:  # past the 2.5 s arming delay
        ap.conn.mav.send(_target(0.0, -2.0))  # 2 m up, accepted and not flown while landed
        m = ap.recv("LOCAL_POSITION_NED", 5.0)
        assert m is not None
        last = m
        assert m.z > -0.05 and abs(m.vz) < 0.05, (m.z, m.vz)
    assert ap.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 1.5) == 0
    m = ap.recv("LOCAL_POSITION_NED", 15.0, lambda m: m.z < -1.4)
    assert m is not None
    hb = ap.recv("HEARTBEAT", 3.0)
    assert hb is not None and hb.custom_mode == GUIDED
    ap.conn.mav.send(_target(1.0, -1.5))
    m = ap.recv("LOCAL_POSITION_NED", 15.0, lambda m: abs(m.x - 1.0) < 0.1 and abs(m.vx) < 0.1)
    assert m is not None and m.z == pytest.approx(-1.5, abs=0.2)
