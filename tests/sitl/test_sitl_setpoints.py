"""Loopback, lockstep: each setpoint path makes physical sense in NED, and runs repeat exactly."""

from __future__ import annotations

import math

import pytest
from sitl_client import (
    HOVER_THROTTLE,
    Lockstep,
    actuator_sp,
    attitude_sp,
    mav,
    position_sp,
)

pytestmark = pytest.mark.loopback

STEPS = 10  # 100 Hz setpoints, 1 kHz plant


def takeoff(start_sitl, *args: str) -> Lockstep:
    """A lockstep SITL in OFFBOARD hovering 2 m up (position setpoints), facing north."""
    s = start_sitl("--lockstep", "--lockstep-steps", str(STEPS), *args)
    ls = Lockstep(s.api, STEPS)
    ls.offboard(lambda i: position_sp(0, 0, -2), prestream=110)
    ls.fly(500, lambda i: position_sp(0, 0, -2))
    assert ls.pos.z == pytest.approx(-2.0, abs=0.1)
    return ls


def test_throttle_above_hover_climbs_below_sinks(start_sitl):
    s = start_sitl("--lockstep", "--lockstep-steps", str(STEPS))
    ls = Lockstep(s.api, STEPS)
    # GIVEN on the ground, throttle below hover: stays on the ground (cannot fall through)
    ls.offboard(lambda i: actuator_sp(throttle=0.5 * HOVER_THROTTLE), prestream=110)
    ls.fly(50, lambda i: actuator_sp(throttle=0.5 * HOVER_THROTTLE))
    assert ls.pos.z == 0.0 and ls.pos.vz == 0.0
    assert s.api.recv("EXTENDED_SYS_STATE", 2.0).landed_state == mav.MAV_LANDED_STATE_ON_GROUND
    # WHEN throttle 20 % above hover for 1 s  THEN it climbs (NED z < 0, vz < 0), level
    ls.fly(100, lambda i: actuator_sp(throttle=1.2 * HOVER_THROTTLE))
    assert ls.pos.z < -0.5 and ls.pos.vz < -0.5
    assert abs(ls.att.roll) < 1e-6 and abs(ls.att.pitch) < 1e-6
    # WHEN throttle 20 % below hover  THEN the climb rate decreases
    vz = ls.pos.vz
    ls.fly(30, lambda i: actuator_sp(throttle=0.8 * HOVER_THROTTLE))
    assert ls.pos.vz > vz + 0.3


def test_positive_roll_torque_rolls_right_and_moves_east(start_sitl):
    ls = takeoff(start_sitl)
    # WHEN a short positive roll torque (FRD x) at hover throttle
    ls.fly(10, lambda i: actuator_sp(roll=0.01, throttle=HOVER_THROTTLE))
    ls.fly(40, lambda i: actuator_sp(throttle=HOVER_THROTTLE / math.cos(ls.att.roll)))
    # THEN roll > 0 (right wing down) and the vehicle accelerates east (+y NED)
    assert ls.att.roll > 0.05 and abs(ls.att.pitch) < 0.01
    assert ls.pos.vy > 0.1 and ls.pos.y > 0.02 and abs(ls.pos.vx) < 0.05


def test_attitude_setpoints_roll_east_pitch_north_and_yaw(start_sitl):
    ls = takeoff(start_sitl)
    tilt = math.radians(10)
    thrust = HOVER_THROTTLE / math.cos(tilt)
    # positive roll -> +East
    ls.fly(150, lambda i: attitude_sp(roll=tilt, thrust=thrust))
    assert ls.att.roll == pytest.approx(tilt, abs=0.02)
    assert ls.pos.vy > 1.0 and abs(ls.pos.vx) < 0.2
    # nose-down pitch (negative in FRD/NED) -> +North
    ls.fly(150, lambda i: attitude_sp(pitch=-tilt, thrust=thrust))
    assert ls.att.pitch == pytest.approx(-tilt, abs=0.02)
    assert ls.pos.vx > 1.0
    # yaw 90 deg (east)
    ls.fly(300, lambda i: attitude_sp(yaw=math.pi / 2))
    assert ls.att.yaw == pytest.approx(math.pi / 2, abs=0.05)


def test_body_rate_setpoint_rotates_the_right_way(start_sitl):
    ls = takeoff(start_sitl)
    # WHEN a positive FRD roll rate of 0.5 rad/s for 0.3 s  THEN roll grows by about 0.15 rad
    ls.fly(30, lambda i: attitude_sp(rates=(0.5, 0.0, 0.0)))
    assert ls.att.rollspeed == pytest.approx(0.5, abs=0.1)
    assert ls.att.roll == pytest.approx(0.15, abs=0.05)
    # and a positive FRD yaw rate turns clockwise seen from above (NED yaw increases)
    yaw0 = ls.att.yaw
    ls.fly(50, lambda i: attitude_sp(rates=(0.0, 0.0, 1.0)))
    assert ls.att.yawspeed == pytest.approx(1.0, abs=0.15)
    assert ls.att.yaw > yaw0 + 0.3


def test_position_setpoint_is_reached(start_sitl):
    ls = takeoff(start_sitl)
    # WHEN asked for 2 m north, 1 m east, 3 m up, facing east  THEN it gets there
    ls.fly(1200, lambda i: position_sp(2.0, 1.0, -3.0, yaw=math.pi / 2))
    p = ls.pos
    assert (p.x, p.y, p.z) == pytest.approx((2.0, 1.0, -3.0), abs=0.1)
    assert math.hypot(p.vx, p.vy) < 0.1
    assert ls.att.yaw == pytest.approx(math.pi / 2, abs=0.05)


def run_script(start_sitl) -> list[tuple]:
    s = start_sitl("--lockstep", "--lockstep-steps", "5", "--scenario", "s3")
    ls = Lockstep(s.api, 5)
    ls.offboard(lambda i: position_sp(0, 0, -1.5), prestream=220)
    ls.fly(300, lambda i: attitude_sp(roll=0.1 * math.sin(i / 30), thrust=0.3))
    ls.fly(200, lambda i: actuator_sp(pitch=0.002 * math.cos(i / 10), throttle=0.27))
    return ls.log


def test_lockstep_runs_are_identical(start_sitl):
    # GIVEN two SITLs in lockstep with disturbances  WHEN the same script flies both
    a = run_script(start_sitl)
    b = run_script(start_sitl)
    # THEN every ATTITUDE and LOCAL_POSITION_NED is identical, timestamps included
    assert len(a) == len(b) > 1000
    assert a == b
    # and the flight did move (the comparison is not between two idle vehicles)
    zs = [dict(m)["z"] for m in a if dict(m)["mavpackettype"] == "LOCAL_POSITION_NED"]
    assert min(zs) < -0.3


def test_nose_down_pitch_torque_moves_north_and_yaw_torque_turns_right(start_sitl):
    ls = takeoff(start_sitl)
    # WHEN a short negative FRD pitch torque (nose down)  THEN pitch < 0 and it goes north
    ls.fly(10, lambda i: actuator_sp(pitch=-0.01, throttle=HOVER_THROTTLE))
    ls.fly(40, lambda i: actuator_sp(throttle=HOVER_THROTTLE / math.cos(ls.att.pitch)))
    assert ls.att.pitch < -0.05 and abs(ls.att.roll) < 0.01
    assert ls.pos.vx > 0.1 and abs(ls.pos.vy) < 0.05
    # WHEN a positive FRD yaw torque  THEN the heading increases (clockwise from above)
    ls.fly(30, lambda i: actuator_sp(yaw=0.05, throttle=HOVER_THROTTLE / math.cos(ls.att.pitch)))
    assert ls.att.yawspeed > 0.05
