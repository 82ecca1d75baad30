"""SITL MAVLink codec without sockets: pymavlink packs, parses; decode gives ENU/FLU values."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mav2
from smc_sitl.flight import AttitudeTarget
from smc_sitl.mavlink_decode import decode
from smc_sitl.mavlink_dialect import FAST_CRC
from smc_sitl.mavlink_encode import encode_param_value, encode_statustext
from smc_sitl.mavlink_inbound import BadInputError
from smc_sitl.mavlink_link import Link
from smc_sitl.mavlink_params import param_from_wire, param_to_wire
from smc_sitl.mavlink_streams import ENCODERS, STREAM_IDS
from smc_sitl.setpoints import ActuatorSetpoint, AttitudeSetpoint, PositionSetpoint
from smc_sitl.telemetry import Telemetry

from smc_offboard.core import frames
from smc_offboard.core.types import VehicleState
from smc_offboard.model.dynamics import from_vehicle_state

TX = mav2.MAVLink(None, 255, 190)
RX = mav2.MAVLink(None, 1, 1)


def wire(msg):
    """Pack with one pymavlink instance, parse with another: what the SITL would receive."""
    return RX.parse_buffer(msg.pack(TX))[0]


def test_fast_crc_path_is_used():
    assert FAST_CRC


def test_actuator_setpoint_decoded_and_checked():
    m = wire(mav2.MAVLink_set_actuator_control_target_message(0, 0, 1, 1, [0.1, -0.2, 0.3, 0.4,
                                                                           0, 0, 0, 0]))
    sp = decode(m).setpoint
    assert isinstance(sp, ActuatorSetpoint)
    assert sp.controls == pytest.approx((0.1, -0.2, 0.3, 0.4))
    for bad in ([math.nan, 0, 0, 0.5], [0, 0, 0, 1.2], [0, 0, -1.5, 0.5]):
        with pytest.raises(BadInputError):
            decode(wire(mav2.MAVLink_set_actuator_control_target_message(0, 0, 1, 1,
                                                                         bad + [0] * 4)))
    with pytest.raises(BadInputError, match="group"):
        decode(wire(mav2.MAVLink_set_actuator_control_target_message(0, 1, 1, 1, [0] * 8)))


def test_attitude_setpoint_frames_and_type_mask():
    # GIVEN roll 0.1, pitch -0.2 (nose down), yaw 0 (north) in NED/FRD
    q = frames.quat_from_euler((0.1, -0.2, 0.0))
    sp = decode(wire(mav2.MAVLink_set_attitude_target_message(0, 1, 1, 7, q, 0, 0, 0,
                                                              0.4))).setpoint
    # THEN in ENU/FLU: roll 0.1, pitch +0.2, yaw pi/2 (north); rates ignored -> NaN
    assert isinstance(sp, AttitudeSetpoint)
    e = frames.euler_from_quat(sp.q_enu_flu)
    assert e == pytest.approx((0.1, 0.2, math.pi / 2))
    assert all(math.isnan(r) for r in sp.rates_flu_rad_s) and sp.thrust == pytest.approx(0.4)
    # body rates only (attitude ignored): FRD (p, q, r) -> FLU (p, -q, -r)
    sp = decode(wire(mav2.MAVLink_set_attitude_target_message(0, 1, 1, 128, [1, 0, 0, 0],
                                                              0.1, 0.2, 0.3, 0.5))).setpoint
    assert sp.q_enu_flu is None
    assert sp.rates_flu_rad_s == pytest.approx((0.1, -0.2, -0.3))
    # ignored thrust -> NaN; out-of-range thrust, NaN rate, zero quaternion -> rejected
    sp = decode(wire(mav2.MAVLink_set_attitude_target_message(0, 1, 1, 64 | 7, q, 0, 0, 0,
                                                              9.0))).setpoint
    assert math.isnan(sp.thrust)
    for mask, qq, rate, thrust in ((7, q, 0, 1.5), (128, q, math.nan, 0.5),
                                   (7, [0, 0, 0, 0], 0, 0.5), (128 | 7, q, 0, 0.5)):
        with pytest.raises(BadInputError):
            decode(wire(mav2.MAVLink_set_attitude_target_message(0, 1, 1, mask, qq, rate,
                                                                 0, 0, thrust)))


def test_position_setpoint_frames_and_type_mask():
    # position (north 1, east 2, down -3), yaw 0 (north); velocity / accel / yaw rate ignored
    m = wire(mav2.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, mav2.MAV_FRAME_LOCAL_NED, 0b1001_1111_1000, 1, 2, -3, 9, 9, 9, 9, 9, 9, 0, 9))
    sp = decode(m).setpoint
    assert isinstance(sp, PositionSetpoint)
    assert sp.pos_enu_m == (2.0, 1.0, 3.0)
    assert all(math.isnan(v) for v in sp.vel_enu_m_s + sp.acc_enu_m_s2)
    assert sp.yaw_enu_rad == pytest.approx(math.pi / 2) and math.isnan(sp.yaw_rate_enu_rad_s)
    # velocity only, NED (1, 0, -1) -> ENU (0, 1, 1)
    m = wire(mav2.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, mav2.MAV_FRAME_LOCAL_NED, 0b1101_1100_0111, 0, 0, 0, 1, 0, -1, 0, 0, 0, 0, 0))
    sp = decode(m).setpoint
    assert sp.vel_enu_m_s == (0.0, 1.0, 1.0) and all(math.isnan(v) for v in sp.pos_enu_m)
    for frame, mask, x in ((mav2.MAV_FRAME_MISSION, 0, 0.0), (1, 0, math.inf),
                           (1, 0b1111_1111_1111 & ~512 & ~0x400 & ~0x800, 0.0)):
        with pytest.raises(BadInputError):
            decode(wire(mav2.MAVLink_set_position_target_local_ned_message(
                0, 1, 1, frame, mask, x, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)))


def test_commands_params_and_other_messages():
    c = decode(wire(mav2.MAVLink_command_long_message(1, 1, 400, 0, 1, math.nan, 0, 0, 0,
                                                      0, 0)))
    assert c.command == 400 and c.params[0] == 1 and math.isnan(c.params[1]) and not c.is_int
    c = decode(wire(mav2.MAVLink_command_int_message(1, 1, 0, 176, 0, 0, 1, 4, 3, 0, 5, 6,
                                                     7.0)))
    assert c.is_int and c.params == (1, 4, 3, 0, 5.0, 6.0, 7.0)
    p = decode(wire(mav2.MAVLink_param_set_message(1, 1, b"COM_OF_LOSS_T", 0.5, 9)))
    assert (p.name, p.value) == ("COM_OF_LOSS_T", 0.5)
    assert decode(wire(mav2.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))) is None


@pytest.mark.parametrize("v", [0, 1, 7, 255, 65535, -1, -100000])
def test_int_params_travel_bytewise(v):
    wire_value, ptype = param_to_wire(v, True)
    assert ptype == mav2.MAV_PARAM_TYPE_INT32
    msg = wire(encode_param_value("X", v, True, 1, 0))
    assert param_from_wire(msg.param_value, msg.param_type) == v or math.isnan(wire_value)
    assert param_to_wire(0.25, False) == (0.25, mav2.MAV_PARAM_TYPE_REAL32)


def test_every_stream_encodes_and_parses_in_ned():
    # GIVEN hovering 2 m up at east 1, north 3, facing east, climbing 0.5 m/s
    s = VehicleState(1.5, (1.0, 3.0, 2.0), (0.0, 0.0, 0.5), (0.1, 0.0, 0.0), (0.0, 0.0, 0.2))
    tgt = AttitudeTarget(frames.quat_from_euler((0.0, 0.0, 0.0)), (0.0, 0.0, 0.0), 0.3)
    t = Telemetry(1_500_000, from_vehicle_state(s), (0.0, 0.0, 9.81), (0.5, 0.5, 0.5, 0.5), tgt,
                  0x81, 6 << 16, 4, 2, (12.0, 5.0, 90, 100.0), (47.0, 8.0, 400.0), 3, False)
    got = {mid: wire(enc(t)) for mid, enc in ENCODERS.items()}
    att = got[STREAM_IDS["attitude"]]
    assert (att.time_boot_ms, att.yaw) == (1500, pytest.approx(math.pi / 2))
    assert att.roll == pytest.approx(0.1) and att.yawspeed == pytest.approx(-0.2)
    lp = got[STREAM_IDS["local_position_ned"]]
    assert (lp.x, lp.y, lp.z, lp.vz) == pytest.approx((3.0, 1.0, -2.0, -0.5))
    imu = got[STREAM_IDS["highres_imu"]]
    assert imu.zacc == pytest.approx(-9.81)  # specific force up = -z FRD
    gp = got[STREAM_IDS["global_position_int"]]
    assert gp.relative_alt == 2000 and gp.lat > 470000000 and gp.hdg == 9000
    assert got[STREAM_IDS["servo_output_raw"]].servo1_raw == 1500
    assert got[STREAM_IDS["extended_sys_state"]].landed_state == 2
    q = got[STREAM_IDS["attitude_quaternion"]]
    assert frames.euler_from_quat((q.q1, q.q2, q.q3, q.q4)) == pytest.approx(
        (0.1, 0.0, math.pi / 2))
    od = got[STREAM_IDS["odometry"]]
    assert (od.x, od.y, od.z) == pytest.approx((3.0, 1.0, -2.0))
    assert got[STREAM_IDS["attitude_target"]].thrust == pytest.approx(0.3)
    ss = got[STREAM_IDS["sys_status"]]
    pre = mav2.MAV_SYS_STATUS_PREARM_CHECK
    assert ss.onboard_control_sensors_present & pre and not ss.onboard_control_sensors_health & pre
    assert ss.voltage_battery == 12000 and ss.errors_comm == 3


@pytest.mark.loopback
def test_link_counts_each_kind_of_bad_datagram():
    link = Link("t", ("127.0.0.1", 0), ("127.0.0.1", 9), 1, 1)
    try:
        good = bytes(mav2.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(TX))
        out: list = []
        assert link._parse(good, out) and len(out) == 1
        assert link._parse(good + good, out) and len(out) == 3  # two frames, one datagram
        bad_crc = bytearray(good)
        bad_crc[-1] ^= 0xFF
        unknown = bytearray(good)
        unknown[7:10] = b"\xef\xcd\xab"
        mav1 = bytes(mav2.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(TX,
                                                                           force_mavlink1=True))
        cases = [(b"hello world", "not_mavlink"), (bytes(bad_crc), "not_mavlink"),
                 (good[:7], "truncated"), (bytes(unknown), "unknown_id")]
        for data, field in cases:
            before = getattr(link.stats, field)
            assert not link._parse(data, out), field
            assert getattr(link.stats, field) == before + 1, field
        assert len(out) == 3
        # and the parser is clean again: the next good frame parses
        assert link._parse(good, out) and len(out) == 4
        # MAVLink 1 is read (as PX4 reads it; QGC falls back to it), counted, not dropped
        total = link.stats.total
        assert link._parse(mav1, out) and len(out) == 5 and out[-1].get_type() == "HEARTBEAT"
        assert link.stats.mavlink1 == 1 and link.stats.total == total
    finally:
        link.close()


@pytest.mark.parametrize("n", [1, 50, 51, 100, 137])
def test_long_statustext_goes_out_in_chunks_that_reassemble(n):
    text = "".join(chr(ord("a") + i % 26) for i in range(n))
    msgs = encode_statustext(4, text, 7)
    parser = mav2.MAVLink(None)
    got = [parser.decode(bytearray(m.pack(mav2.MAVLink(None, 1, 1)))) for m in msgs]
    assert all(g.get_type() == "STATUSTEXT" and g.severity == 4 for g in got)
    if n <= 50:
        assert len(got) == 1 and got[0].id == 0 and got[0].text == text
        return
    assert {g.id for g in got} == {7}
    assert [g.chunk_seq for g in got] == list(range(len(got)))
    assert len(got[-1].text) < 50  # the last chunk says it is the last
    assert "".join(g.text for g in got) == text
