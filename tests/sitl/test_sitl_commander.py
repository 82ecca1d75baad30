"""Commander state machine (no sockets): arming checks, offboard rules, failsafes, mode codes."""

from __future__ import annotations

import dataclasses

import pytest
from pymavlink.dialects.v20 import common as mav2
from smc_sitl.autopilot import AutoSub, Commander, MainMode
from smc_sitl.config import load_sitl
from smc_sitl.status import FORCE_MAGIC, Result, Severity, SystemStatus

from smc_offboard.wire.flight_modes import px4_custom_mode, px4_split


@pytest.fixture
def cfg():
    return load_sitl()


def stream(c: Commander, t0: float, t1: float, hz: float) -> float:
    t = t0
    while t <= t1 + 1e-9:
        c.on_setpoint(t)
        t += 1.0 / hz
    return t1


def test_protocol_numbers_match_mavlink():
    assert FORCE_MAGIC == 21196
    assert Result.TEMPORARILY_REJECTED == mav2.MAV_RESULT_TEMPORARILY_REJECTED
    assert Result.UNSUPPORTED == mav2.MAV_RESULT_UNSUPPORTED
    assert SystemStatus.CRITICAL == mav2.MAV_STATE_CRITICAL
    assert Severity.CRITICAL == mav2.MAV_SEVERITY_CRITICAL
    # PX4 px4_custom_mode.h: AUTO.LAND = main 4, sub 6 -> 0x06040000
    assert px4_custom_mode(MainMode.AUTO, AutoSub.LAND) == 0x06040000
    assert px4_custom_mode(MainMode.OFFBOARD, 0) == 0x00060000
    assert px4_split(0x03040000) == (4, 3)


def test_arming_checks_and_force(cfg):
    c = Commander(cfg)
    # in flight: refused unless forced
    assert c.arm(0.0, True, False, landed=False, tilt_rad=0.0) == Result.TEMPORARILY_REJECTED
    assert not c.armed and "not landed" in c.events[-1].text
    # tilted on the ground: refused
    assert c.arm(0.0, True, False, landed=True, tilt_rad=1.2) == Result.TEMPORARILY_REJECTED
    # forced: accepted anyway
    assert c.arm(0.0, True, True, landed=False, tilt_rad=0.0) == Result.ACCEPTED and c.armed
    # disarm in flight refused, forced accepted
    assert c.arm(1.0, False, False, landed=False, tilt_rad=0.0) == Result.TEMPORARILY_REJECTED
    assert c.arm(1.0, False, True, landed=False, tilt_rad=0.0) == Result.ACCEPTED
    assert not c.armed
    # arming twice is harmless
    assert c.arm(2.0, True, False, landed=True, tilt_rad=0.0) == Result.ACCEPTED
    assert c.arm(2.0, True, False, landed=True, tilt_rad=0.0) == Result.ACCEPTED
    # PX4 HEARTBEAT.hpp: custom mode, armed, and Position's manual-input + stabilize flags
    assert c.base_mode == 0x81 | 0x40 | 0x10 and c.system_status == SystemStatus.ACTIVE


def test_offboard_available_while_the_last_setpoint_is_younger_than_com_of_loss_t(cfg):
    """PX4 1.14 offboardCheck: no minimum stream; MAVSDK sends one setpoint and switches."""
    c = Commander(cfg)
    loss_t = cfg.offboard.loss_timeout_s
    # GIVEN no setpoint ever  THEN OFFBOARD is refused
    assert c.set_mode(0.0, MainMode.OFFBOARD, 0) == Result.TEMPORARILY_REJECTED
    # WHEN one setpoint arrives  THEN OFFBOARD is available at once and until COM_OF_LOSS_T
    c.on_setpoint(10.0)
    assert c.offboard_signal(10.0) and c.offboard_signal(10.0 + loss_t - 0.001)
    assert not c.offboard_signal(10.0 + loss_t)
    assert c.set_mode(10.0, MainMode.OFFBOARD, 0) == Result.ACCEPTED
    assert c.mode == (MainMode.OFFBOARD, AutoSub.NONE)
    # AND arming in OFFBOARD needs it too
    assert c.arm(10.0 + loss_t + 0.1, True, False, True, 0.0) == Result.TEMPORARILY_REJECTED
    c.on_setpoint(12.0)
    assert c.arm(12.0, True, False, True, 0.0) == Result.ACCEPTED


@pytest.mark.parametrize(("action", "mode"), [(0, AutoSub.LAND), (1, AutoSub.LOITER)])
def test_loss_failsafe_after_timeout(cfg, action, mode):
    cfg = dataclasses.replace(cfg, offboard=dataclasses.replace(cfg.offboard, loss_action=action))
    c = Commander(cfg, armed=True)
    stream(c, 0.0, 2.0, 50.0)
    assert c.set_mode(2.0, MainMode.OFFBOARD, 0) == Result.ACCEPTED
    # just before COM_OF_LOSS_T nothing happens; just after it, the failsafe mode
    c.update(2.0 + cfg.offboard.loss_timeout_s - 0.01, landed=False)
    assert c.main == MainMode.OFFBOARD and not c.failsafe
    c.update(2.0 + cfg.offboard.loss_timeout_s + 0.01, landed=False)
    assert c.mode == (MainMode.AUTO, mode)
    assert c.failsafe and c.system_status == SystemStatus.CRITICAL
    assert any("Failsafe" in e.text for e in c.events)


def test_no_loss_failsafe_while_disarmed(cfg):
    c = Commander(cfg)
    stream(c, 0.0, 2.0, 50.0)
    assert c.set_mode(2.0, MainMode.OFFBOARD, 0) == Result.ACCEPTED
    c.update(10.0, landed=True)
    assert c.main == MainMode.OFFBOARD and not c.failsafe
    # and arming then needs the stream again
    assert c.arm(10.0, True, False, True, 0.0) == Result.TEMPORARILY_REJECTED


def test_auto_disarm_after_landing_and_preflight(cfg):
    c = Commander(cfg)
    assert c.arm(0.0, True, False, True, 0.0) == Result.ACCEPTED
    c.update(0.5, landed=False)  # took off
    c.update(5.0, landed=True)  # landed
    c.update(5.0 + cfg.commander.disarm_land_s - 0.01, landed=True)
    assert c.armed
    c.update(5.0 + cfg.commander.disarm_land_s, landed=True)
    assert not c.armed
    # armed and never taken off: COM_DISARM_PRFLT
    c2 = Commander(cfg)
    c2.arm(0.0, True, False, True, 0.0)
    c2.update(cfg.commander.disarm_preflight_s - 0.01, landed=True)
    assert c2.armed
    c2.update(cfg.commander.disarm_preflight_s, landed=True)
    assert not c2.armed


def test_modes_supported_and_not(cfg):
    c = Commander(cfg)
    assert c.set_mode(0.0, MainMode.AUTO, AutoSub.LOITER) == Result.ACCEPTED
    assert c.custom_mode == px4_custom_mode(4, 3)
    # AUTO alone is Mission (PX4 commander), which needs a mission
    assert c.set_mode(0.0, MainMode.AUTO, 0) == Result.TEMPORARILY_REJECTED
    c.mission_available = True
    assert c.set_mode(0.0, MainMode.AUTO, 0) == Result.ACCEPTED
    assert c.mode == (MainMode.AUTO, AutoSub.MISSION)
    assert c.set_mode(0.0, MainMode.AUTO, AutoSub.RTL) == Result.ACCEPTED
    assert c.set_mode(0.0, MainMode.MANUAL, 0) == Result.UNSUPPORTED
    assert c.set_mode(0.0, 99, 0) == Result.DENIED
    assert c.set_mode(0.0, MainMode.AUTO, 42) == Result.DENIED
    c.set_mode(0.0, MainMode.AUTO, AutoSub.TAKEOFF)
    c.takeoff_complete()
    assert c.mode == (MainMode.AUTO, AutoSub.LOITER)
