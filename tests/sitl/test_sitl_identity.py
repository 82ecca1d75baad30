"""Loopback, real time: identity, commands, arming, offboard rules, failsafe, parameters."""

from __future__ import annotations

import math
import struct
import time

import pytest
from sitl_client import SYSID, actuator_sp, mav

pytestmark = pytest.mark.loopback

MODE_POSCTL = 3 << 16
MODE_OFFBOARD = 6 << 16


def test_heartbeat_fields_and_rate(start_sitl):
    # GIVEN a SITL  WHEN listening on the GCS link
    s = start_sitl()
    beats, t = [], []
    end = time.monotonic() + 2.6
    while time.monotonic() < end:
        hb = s.gcs.recv("HEARTBEAT", 2.0)
        assert hb is not None
        beats.append(hb)
        t.append(time.monotonic())
    # THEN PX4 quadrotor identity from 1/1, custom mode POSCTL, disarmed, standby, at 1 Hz
    hb = beats[-1]
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 1)
    assert (hb.autopilot, hb.type) == (mav.MAV_AUTOPILOT_PX4, mav.MAV_TYPE_QUADROTOR)
    # PX4 HEARTBEAT.hpp: Position has manual input and stabilize on top of the custom mode
    assert hb.base_mode == (mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
                            | mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
                            | mav.MAV_MODE_FLAG_STABILIZE_ENABLED)
    assert hb.custom_mode == MODE_POSCTL
    assert hb.system_status == mav.MAV_STATE_STANDBY
    assert hb.get_msgbuf()[0] == 0xFD  # MAVLink 2
    periods = [b - a for a, b in zip(t[1:], t[2:])]  # the first may be the start-up one
    # 1 Hz on average; each beat as received, allowing a loaded machine's delivery delay
    assert periods and 0.8 < sum(periods) / len(periods) < 1.2
    assert all(0.5 < p < 1.5 for p in periods)


def test_arm_ack_then_armed_bit_and_disarm(start_sitl):
    s = start_sitl()
    # WHEN arming on the ground in Position mode
    assert s.gcs.arm() == mav.MAV_RESULT_ACCEPTED
    assert s.gcs.recv("STATUSTEXT", 2.0, lambda m: "Armed" in m.text) is not None
    # THEN the next heartbeat has SAFETY_ARMED and the system is active
    hb = s.gcs.recv("HEARTBEAT", 2.0)
    assert hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.system_status == mav.MAV_STATE_ACTIVE
    # AND disarming on the ground is accepted and clears the bit
    assert s.gcs.arm(False) == mav.MAV_RESULT_ACCEPTED
    hb = s.gcs.recv("HEARTBEAT", 2.0)
    assert not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED


def test_commands_nan_params_command_int_and_unsupported(start_sitl):
    s = start_sitl()
    nan = math.nan
    # NaN in unused params of DO_SET_MODE is legal (AUTO.LOITER)
    assert s.gcs.command(mav.MAV_CMD_DO_SET_MODE, 1, 4, 3, nan, nan, nan, nan) == 0
    hb = s.gcs.recv("HEARTBEAT", 2.0)
    assert hb.custom_mode == (4 << 16) | (3 << 24)
    # a NaN where a value is needed is refused, not a crash
    assert s.gcs.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, nan) == mav.MAV_RESULT_DENIED
    # COMMAND_INT is answered too
    assert s.gcs.command(mav.MAV_CMD_DO_SET_MODE, 1, 3, 0, use_int=True) == 0
    assert s.gcs.command(mav.MAV_CMD_DO_SET_MODE, 1, 6, 0, use_int=True) == (
        mav.MAV_RESULT_TEMPORARILY_REJECTED)
    # an unknown command gets UNSUPPORTED
    assert s.gcs.command(mav.MAV_CMD_DO_SET_SERVO, 1, 1500) == mav.MAV_RESULT_UNSUPPORTED
    # REQUEST_MESSAGE AUTOPILOT_VERSION: the message, then ACCEPTED
    assert s.gcs.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == 0
    av = s.gcs.recv("AUTOPILOT_VERSION", 2.0)
    assert av.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert s.gcs.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_HOME_POSITION) == 0
    assert s.gcs.recv("HOME_POSITION", 2.0).latitude == pytest.approx(473977420, abs=2)
    # a command to another system is not for us: no ACK
    s.gcs.conn.mav.command_long_send(SYSID + 1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                     1, 0, 0, 0, 0, 0, 0)
    assert s.gcs.recv("COMMAND_ACK", 0.5) is None
    # TIMESYNC and PING are answered
    s.gcs.conn.mav.timesync_send(0, 123456)
    assert s.gcs.recv("TIMESYNC", 2.0, lambda m: m.ts1 == 123456 and m.tc1 > 0) is not None
    s.gcs.conn.mav.ping_send(42, 7, 0, 0)
    assert s.gcs.recv("PING", 2.0, lambda m: m.seq == 7 and m.target_system == 255)


def test_offboard_refused_without_setpoint_accepted_right_after_one(start_sitl):
    s = start_sitl()
    # GIVEN no setpoint  THEN OFFBOARD and arming in it are refused
    assert s.api.set_mode(6) == mav.MAV_RESULT_TEMPORARILY_REJECTED
    assert s.api.recv("STATUSTEXT", 2.0, lambda m: "Offboard" in m.text) is not None
    # WHEN one setpoint is sent and the switch follows at once (MAVSDK's offboard.start())
    # THEN OFFBOARD is accepted, and arming in it too (PX4 1.14 offboardCheck: the last
    # setpoint is younger than COM_OF_LOSS_T)
    s.api.send(actuator_sp(throttle=0.0))
    assert s.api.set_mode(6) == mav.MAV_RESULT_ACCEPTED
    s.api.send(actuator_sp(throttle=0.0))
    assert s.api.arm() == mav.MAV_RESULT_ACCEPTED
    hb = s.api.recv("HEARTBEAT", 2.0)
    assert hb.custom_mode == MODE_OFFBOARD
    assert hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
    # (actuator controls: no attitude control, so no STABILIZE flag, as PX4's control mode)
    assert not hb.base_mode & mav.MAV_MODE_FLAG_STABILIZE_ENABLED
    # WHEN COM_OF_LOSS_T passes without one, after a disarm  THEN refused again
    assert s.api.arm(False) == mav.MAV_RESULT_ACCEPTED
    assert s.api.set_mode(3) == mav.MAV_RESULT_ACCEPTED
    time.sleep(1.3)
    assert s.api.set_mode(6) == mav.MAV_RESULT_TEMPORARILY_REJECTED


def _time_ms(s) -> int:
    return s.api.recv("ATTITUDE", 2.0).time_boot_ms


def test_offboard_loss_failsafe_fires_within_timeout(start_sitl):
    s = start_sitl()
    s.api.conn.mav.param_set_send(SYSID, 1, b"COM_OF_LOSS_T", 0.5, mav.MAV_PARAM_TYPE_REAL32)
    assert s.api.recv("PARAM_VALUE", 2.0, lambda m: m.param_id == "COM_OF_LOSS_T"
                      ).param_value == pytest.approx(0.5)
    s.api.stream(actuator_sp(throttle=0.4), 1.2)
    assert s.api.set_mode(6) == mav.MAV_RESULT_ACCEPTED
    assert s.api.arm() == mav.MAV_RESULT_ACCEPTED
    s.api.send(actuator_sp(throttle=0.4))
    s.api.drain()
    t_last = _time_ms(s)  # simulated time of (just after) the last setpoint
    # WHEN the setpoints stop  THEN a failsafe STATUSTEXT within COM_OF_LOSS_T + 0.2 s
    st = s.api.recv("STATUSTEXT", 3.0, lambda m: "Failsafe" in m.text)
    assert st is not None
    t_fs = _time_ms(s)
    assert 0.5 - 0.05 <= (t_fs - t_last) / 1000 <= 0.5 + 0.2
    assert "landing" in st.text  # COM_OBL_ACT = 0
    hb = s.api.recv("HEARTBEAT", 2.0)
    assert hb.custom_mode == (4 << 16) | (6 << 24)  # AUTO.LAND
    assert hb.system_status == mav.MAV_STATE_CRITICAL


def _param(client, name: str):
    client.conn.mav.param_request_read_send(SYSID, 1, name.encode(), -1)
    return client.recv("PARAM_VALUE", 2.0, lambda m: m.param_id == name)


def test_param_list_read_set_round_trip(start_sitl):
    s = start_sitl()
    g = s.gcs
    # list: every parameter once, with a consistent count and indices
    g.conn.mav.param_request_list_send(SYSID, 1)
    # PX4 sends the _HASH_CHECK first (index -1: 65535 on the wire, UINT32), then the list
    first = g.recv("PARAM_VALUE", 2.0)
    assert first.param_id == "_HASH_CHECK" and first.param_index == 65535
    assert first.param_type == mav.MAV_PARAM_TYPE_UINT32
    first = g.recv("PARAM_VALUE", 2.0)
    seen = {first.param_index: first.param_id}
    while len(seen) < first.param_count:
        m = g.recv("PARAM_VALUE", 2.0)
        assert m is not None, f"got {len(seen)} of {first.param_count}"
        seen[m.param_index] = m.param_id
    names = set(seen.values())
    assert {"COM_OF_LOSS_T", "COM_OBL_ACT", "MC_ROLLRATE_P", "MPC_XY_P", "SIM_MASS",
            "SIM_RX_DROPPED"} <= names
    assert len(names) == first.param_count
    # read by name and by index agree
    v = _param(g, "COM_OF_LOSS_T")
    assert v.param_value == pytest.approx(1.0) and v.param_type == mav.MAV_PARAM_TYPE_REAL32
    g.conn.mav.param_request_read_send(SYSID, 1, b"", v.param_index)
    assert g.recv("PARAM_VALUE", 2.0).param_id == "COM_OF_LOSS_T"
    # set, then read back
    g.conn.mav.param_set_send(SYSID, 1, b"COM_OF_LOSS_T", 2.5, mav.MAV_PARAM_TYPE_REAL32)
    assert g.recv("PARAM_VALUE", 2.0).param_value == pytest.approx(2.5)
    assert _param(g, "COM_OF_LOSS_T").param_value == pytest.approx(2.5)
    # out of range and read-only values are refused: the old value comes back
    g.conn.mav.param_set_send(SYSID, 1, b"COM_OF_LOSS_T", -3.0, mav.MAV_PARAM_TYPE_REAL32)
    assert g.recv("PARAM_VALUE", 2.0).param_value == pytest.approx(2.5)
    g.conn.mav.param_set_send(SYSID, 1, b"SIM_MASS", 5.0, mav.MAV_PARAM_TYPE_REAL32)
    assert g.recv("PARAM_VALUE", 2.0).param_value == pytest.approx(1.32)
    # INT32 parameters travel bytewise (PX4): set COM_OBL_ACT = 1
    as_float = struct.unpack("<f", struct.pack("<i", 1))[0]
    g.conn.mav.param_set_send(SYSID, 1, b"COM_OBL_ACT", as_float, mav.MAV_PARAM_TYPE_INT32)
    m = g.recv("PARAM_VALUE", 2.0, lambda m: m.param_id == "COM_OBL_ACT")
    assert m.param_type == mav.MAV_PARAM_TYPE_INT32
    assert struct.unpack("<i", struct.pack("<f", m.param_value))[0] == 1
