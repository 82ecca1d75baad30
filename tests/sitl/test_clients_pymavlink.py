"""Client compatibility with pymavlink, message by message as the real clients send them:
QGroundControl's connect sequence (PROTOCOL_VERSION, its MAVLink 1 fallback, capabilities,
the parameter hash and list, the mission / fence / rally lists, component metadata over FTP),
MAVROS's ``set_mode`` (SET_MODE), the PX4 rules on targets and partners, the parameters
clients look up, the release's identity, setpoint frames, and the mission protocol."""

from __future__ import annotations

import math
import struct
import time

import pytest
from sitl_client import HOVER_THROTTLE, SYSID, Client, Lockstep, actuator_sp, attitude_sp, mav
from smc_sitl import ftp
from smc_sitl import mavlink_dialect as ml

pytestmark = pytest.mark.loopback

# the two messages pymavlink's common lacks: let the client parse them too
for _cls in (ml.MAVLinkProtocolVersionMessage, ml.MAVLinkComponentMetadataMessage):
    mav.mavlink_map.setdefault(_cls.id, _cls)

PX4_113 = (1 << 24) | (13 << 16) | (3 << 8) | 255
PX4_114 = (1 << 24) | (14 << 16) | (3 << 8) | 255
CAP_ACTUATOR = 1024  # SET_ACTUATOR_TARGET (RESERVED3 in current MAVLink: it is gone)
AUTO_LOITER = (4 << 16) | (3 << 24)


def _param(client: Client, name: str):
    client.conn.mav.param_request_read_send(SYSID, 1, name.encode(), -1)
    return client.recv("PARAM_VALUE", 5.0, lambda m: m.param_id == name)


def _int(v: float) -> int:
    return struct.unpack("<i", struct.pack("<f", v))[0]


def _set(client: Client, name: str, value: float, is_int: bool = False):
    wire = struct.unpack("<f", struct.pack("<i", int(value)))[0] if is_int else value
    ptype = mav.MAV_PARAM_TYPE_INT32 if is_int else mav.MAV_PARAM_TYPE_REAL32
    client.conn.mav.param_set_send(SYSID, 1, name.encode(), wire, ptype)
    return client.recv("PARAM_VALUE", 5.0, lambda m: m.param_id == name)


def test_qgc_connect_sequence_and_mavlink1_fallback(start_sitl):
    s = start_sitl()
    g = s.gcs
    # 1. QGC asks for PROTOCOL_VERSION: ACK, then PROTOCOL_VERSION 200 (min 100, max 200)
    assert g.command(mav.MAV_CMD_REQUEST_PROTOCOL_VERSION, 1) == mav.MAV_RESULT_ACCEPTED
    pv = g.recv("PROTOCOL_VERSION", 5.0)
    assert (pv.version, pv.min_version, pv.max_version) == (200, 100, 200)
    # 2. a QGC whose request failed talks MAVLink 1 from then on: it is read
    g.conn.mav.command_long_send(SYSID, 1, mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 0, 1,
                                 0, 0, 0, 0, 0, 0, force_mavlink1=True)
    av = g.recv("AUTOPILOT_VERSION", 5.0)
    assert av.flight_sw_version == PX4_113 and av.capabilities & CAP_ACTUATOR
    assert av.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    assert av.capabilities & mav.MAV_PROTOCOL_CAPABILITY_FTP
    g.drain()
    g.conn.mav.command_long_send(SYSID, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0,
                                 0, force_mavlink1=True)
    ack = g.recv("COMMAND_ACK", 5.0, lambda m: m.command == 400)
    assert ack.result == mav.MAV_RESULT_ACCEPTED
    assert g.arm(False) == mav.MAV_RESULT_ACCEPTED
    # 3. parameters: _HASH_CHECK by name, then the ones QGC cannot do without
    g.conn.mav.param_request_read_send(SYSID, 1, b"_HASH_CHECK", -1)
    h = g.recv("PARAM_VALUE", 5.0, lambda m: m.param_id == "_HASH_CHECK")
    assert h.param_type == mav.MAV_PARAM_TYPE_UINT32
    for name in ("BAT_CRIT_THR", "BAT_EMERGEN_THR", "BAT_LOW_THR", "CAL_ACC0_ID",
                 "CAL_GYRO0_ID", "CAL_MAG0_ID", "CAL_MAG0_ROT", "CAL_MAG1_ID", "CAL_MAG1_ROT",
                 "CAL_MAG2_ID", "CAL_MAG2_ROT", "CAL_MAG3_ID", "CAL_MAG3_ROT", "SENS_BOARD_ROT",
                 "SENS_BOARD_X_OFF", "SENS_BOARD_Y_OFF", "SENS_BOARD_Z_OFF", "SENS_DPRES_OFF",
                 "TRIG_MODE", "UAVCAN_ENABLE", "SYS_PARAM_VER", "SYS_HITL", "MPC_THR_HOVER",
                 "MPC_XY_CRUISE", "RTL_RETURN_ALT"):
        assert _param(g, name) is not None, name
    # the hash changes with a value (QGC's cache check)
    _set(g, "MPC_XY_CRUISE", 6.0)
    g.conn.mav.param_request_read_send(SYSID, 1, b"_HASH_CHECK", -1)
    assert g.recv("PARAM_VALUE", 5.0, lambda m: m.param_id == "_HASH_CHECK"
                  ).param_value != h.param_value
    # 4. the mission, fence and rally lists: MISSION_COUNT 0 each, at once
    for mt in (0, 1, 2):
        g.conn.mav.mission_request_list_send(SYSID, 1, mt)
        c = g.recv("MISSION_COUNT", 5.0, lambda m, mt=mt: m.mission_type == mt)
        assert c is not None and c.count == 0
    # 5. component metadata: where the file is, then FTP says at once that it is not there
    assert g.command(mav.MAV_CMD_REQUEST_MESSAGE, ml.MSG_ID_COMPONENT_METADATA) == 0
    meta = g.recv("COMPONENT_METADATA", 5.0)
    assert meta.uri.rstrip(b"\0").decode().startswith("mftp://")
    t0 = time.monotonic()
    g.conn.mav.file_transfer_protocol_send(0, SYSID, 1, ftp.request(
        ftp.OPEN_FILE_RO, seq=7, path="/etc/extras/component_general.json.xz"))
    r = ftp.decode(g.recv("FILE_TRANSFER_PROTOCOL", 5.0).payload)
    assert time.monotonic() - t0 < 1.0
    assert (r["opcode"], r["req_opcode"], r["seq_number"]) == (ftp.NAK, ftp.OPEN_FILE_RO, 8)
    assert r["data"] == bytes((ftp.ERR_FAIL_ERRNO, 2))  # ENOENT, as PX4
    g.conn.mav.file_transfer_protocol_send(0, SYSID, 1, ftp.request(ftp.LIST_DIRECTORY, 8,
                                                                    "/"))
    r = ftp.decode(g.recv("FILE_TRANSFER_PROTOCOL", 5.0).payload)
    assert r["opcode"] == ftp.NAK and r["data"] == bytes((ftp.ERR_EOF,))


def test_mavros_set_mode_and_command_targets(start_sitl):
    s = start_sitl()
    g = s.gcs
    # MAVROS set_mode "AUTO.LOITER": SET_MODE(base CUSTOM_MODE_ENABLED, PX4 custom mode)
    g.conn.mav.set_mode_send(SYSID, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, AUTO_LOITER)
    ack = g.recv("COMMAND_ACK", 5.0, lambda m: m.command == mav.MAV_CMD_DO_SET_MODE)
    assert ack.result == mav.MAV_RESULT_ACCEPTED
    hb = g.recv("HEARTBEAT", 5.0, lambda m: m.custom_mode == AUTO_LOITER)
    assert hb is not None
    # HEARTBEAT.hpp: AUTO modes have auto, guided and stabilize
    assert hb.base_mode & mav.MAV_MODE_FLAG_AUTO_ENABLED
    assert hb.base_mode & mav.MAV_MODE_FLAG_GUIDED_ENABLED
    assert not hb.base_mode & mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    # "OFFBOARD" with no setpoint: TEMPORARILY_REJECTED, as PX4
    g.conn.mav.set_mode_send(SYSID, 1, 6 << 16)
    ack = g.recv("COMMAND_ACK", 5.0, lambda m: m.command == mav.MAV_CMD_DO_SET_MODE)
    assert ack.result == mav.MAV_RESULT_TEMPORARILY_REJECTED
    # commands to system 0: only the capability requests are answered (evaluate_target_ok)
    g.drain()
    g.conn.mav.command_long_send(0, 0, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    assert g.recv("COMMAND_ACK", 0.7) is None
    g.conn.mav.command_long_send(0, 0, mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 0, 1, 0, 0,
                                 0, 0, 0, 0)
    assert g.recv("COMMAND_ACK", 5.0).result == mav.MAV_RESULT_ACCEPTED
    assert g.recv("AUTOPILOT_VERSION", 5.0) is not None


def test_udp_partner_is_the_first_peer(start_sitl):
    s = start_sitl()
    intruder = Client("intruder")
    try:
        addr = next(iter(s.gcs.conn.clients)) if s.gcs.conn.clients else None
        assert addr is not None
        s.gcs.conn.mav.heartbeat_send(6, 8, 0, 0, 4)  # the GCS speaks first: the partner
        intruder.conn.port.sendto(bytes(mav.MAVLink_command_long_message(
            SYSID, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0, 0, 0, 0, 0, 0, 0, 0).pack(
            intruder.conn.mav)), addr)
        # the SITL reads it (an ACK goes out) but to its first partner, the GCS client
        assert s.gcs.recv("COMMAND_ACK", 5.0) is not None
        assert intruder.recv("HEARTBEAT", 1.5) is None
    finally:
        intruder.close()


def test_parameters_do_what_they_do_in_px4(start_sitl):
    s = start_sitl()
    g = s.gcs
    # MPC_THR_HOVER is this vehicle's hover throttle (PX4's usual 0.5 would not hover it)
    assert _param(g, "MPC_THR_HOVER").param_value == pytest.approx(HOVER_THROTTLE, abs=1e-3)
    # CAL_ACC0_ID = 0: an uncalibrated accelerometer refuses arming and reports unhealthy
    assert _int(_param(g, "CAL_ACC0_ID").param_value) != 0
    _set(g, "CAL_ACC0_ID", 0, is_int=True)
    assert g.arm() == mav.MAV_RESULT_TEMPORARILY_REJECTED
    st = g.recv("SYS_STATUS", 3.0)
    assert not st.onboard_control_sensors_health & mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    assert not st.onboard_control_sensors_health & mav.MAV_SYS_STATUS_PREARM_CHECK
    _set(g, "CAL_ACC0_ID", 1310988, is_int=True)
    # a magnetometer 1 that is not there
    _set(g, "CAL_MAG1_ID", 12345, is_int=True)
    assert g.arm() == mav.MAV_RESULT_TEMPORARILY_REJECTED
    _set(g, "CAL_MAG1_ID", 0, is_int=True)
    assert g.arm() == mav.MAV_RESULT_ACCEPTED
    # out of PX4's range: refused, the old value comes back
    assert _set(g, "MPC_XY_CRUISE", 50.0).param_value == pytest.approx(5.0)


@pytest.mark.parametrize("version", ["1.14", "1.15"])
def test_px4_1_14_plus_identity_and_no_actuator_controls(start_sitl, version):
    s = start_sitl("--px4-version", version)
    a = s.api
    assert a.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == 0
    av = a.recv("AUTOPILOT_VERSION", 5.0)
    minor = int(version.split(".")[1])
    assert (av.flight_sw_version >> 24, (av.flight_sw_version >> 16) & 0xFF) == (1, minor)
    assert av.flight_sw_version & 0xFF == 255  # FIRMWARE_VERSION_TYPE_OFFICIAL
    assert not av.capabilities & CAP_ACTUATOR
    # SET_ACTUATOR_CONTROL_TARGET is ignored: it gives no offboard signal (1.14+ takes the
    # mode while disarmed and refuses to arm in it)
    a.stream(actuator_sp(throttle=0.3), 0.3, 0.02)
    assert a.set_mode(6) == mav.MAV_RESULT_ACCEPTED
    assert a.arm() == mav.MAV_RESULT_TEMPORARILY_REJECTED
    # attitude setpoints are taken
    a.send(attitude_sp())
    assert a.arm() == mav.MAV_RESULT_ACCEPTED
    # the offboard-loss action is COM_OBL_RC_ACT there; COM_OBL_ACT is gone
    assert _param(a, "COM_OBL_RC_ACT") is not None
    assert _param(a, "COM_OBL_ACT") is None
    ignored = _param(a, "SIM_RX_IGNORED")
    assert _int(ignored.param_value) > 5


def test_px4_1_13_default_identity(start_sitl):
    s = start_sitl()
    assert s.api.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == 0
    av = s.api.recv("AUTOPILOT_VERSION", 5.0)
    assert av.flight_sw_version == PX4_113 and av.capabilities & CAP_ACTUATOR
    assert _int(_param(s.api, "SIM_PX4_VER").param_value) == 113


def test_mission_protocol_upload_download_clear_and_errors(start_sitl):
    s = start_sitl()
    g = s.gcs
    lat, lon = int(47.397742e7), int(8.545594e7)
    items = [(22, 0, 0, 5.0), (16, lat + 900, lon, 5.0), (21, lat + 900, lon, 0.0)]

    def send_item(seq: int, float_item: bool = False) -> None:
        cmd, x, y, z = items[seq]
        if float_item:  # the legacy MISSION_ITEM: degrees
            g.conn.mav.mission_item_send(SYSID, 1, seq, 6, cmd, 0, 1, 0, 0, 0, math.nan,
                                         x * 1e-7, y * 1e-7, z)
        else:
            g.conn.mav.mission_item_int_send(SYSID, 1, seq, 6, cmd, 0, 1, 0, 0, 0, math.nan,
                                             x, y, z)

    # upload: COUNT -> REQUEST_INT 0..2 -> ITEM_INT -> ACK accepted
    g.conn.mav.mission_count_send(SYSID, 1, len(items), 0)
    for seq in range(len(items)):
        req = g.recv("MISSION_REQUEST_INT", 5.0)
        assert req.seq == seq
        send_item(seq, float_item=seq == 1)
    assert g.recv("MISSION_ACK", 5.0).type == mav.MAV_MISSION_ACCEPTED
    # an unanswered request is sent again
    g.conn.mav.mission_count_send(SYSID, 1, 1, 1)  # fence, 1 item
    assert g.recv("MISSION_REQUEST_INT", 5.0).seq == 0
    assert g.recv("MISSION_REQUEST_INT", 5.0).seq == 0  # retry
    g.conn.mav.mission_item_int_send(SYSID, 1, 0, 5, 5003, 0, 1, 30.0, 0, 0, 0, lat, lon, 0, 1)
    assert g.recv("MISSION_ACK", 5.0, lambda m: m.mission_type == 1).type == 0
    # download: the same items back, as MISSION_ITEM_INT
    g.conn.mav.mission_request_list_send(SYSID, 1, 0)
    assert g.recv("MISSION_COUNT", 5.0).count == 3
    for seq in range(3):
        g.conn.mav.mission_request_int_send(SYSID, 1, seq, 0)
        it = g.recv("MISSION_ITEM_INT", 5.0)
        assert (it.seq, it.command) == (seq, items[seq][0])
        tol = 20 if seq == 1 else 0  # item 1 went up as a float MISSION_ITEM (float32 deg)
        assert it.x == pytest.approx(items[seq][1], abs=tol)
        assert it.y == pytest.approx(items[seq][2], abs=tol)
    g.conn.mav.mission_ack_send(SYSID, 1, 0, 0)
    g.conn.mav.mission_request_int_send(SYSID, 1, 9, 0)
    assert g.recv("MISSION_ACK", 5.0).type == mav.MAV_MISSION_INVALID_SEQUENCE
    # MISSION_CURRENT is there once a second
    assert g.recv("MISSION_CURRENT", 2.5).total == 3
    # an unsupported command is refused, and the old mission stays
    g.conn.mav.mission_count_send(SYSID, 1, 1, 0)
    g.recv("MISSION_REQUEST_INT", 5.0)
    g.conn.mav.mission_item_int_send(SYSID, 1, 0, 6, 31000, 0, 1, 0, 0, 0, 0, lat, lon, 5.0)
    assert g.recv("MISSION_ACK", 5.0).type == mav.MAV_MISSION_UNSUPPORTED
    g.conn.mav.mission_request_list_send(SYSID, 1, 0)
    assert g.recv("MISSION_COUNT", 5.0).count == 3
    # clear
    g.conn.mav.mission_clear_all_send(SYSID, 1, 0)
    assert g.recv("MISSION_ACK", 5.0).type == mav.MAV_MISSION_ACCEPTED
    g.conn.mav.mission_request_list_send(SYSID, 1, 0)
    assert g.recv("MISSION_COUNT", 5.0).count == 0
    assert g.command(mav.MAV_CMD_MISSION_START, 0, 0) == mav.MAV_RESULT_DENIED


def test_gps_raw_int_interval_and_new_streams(start_sitl):
    s = start_sitl()
    a = s.api
    assert a.set_interval(mav.MAVLINK_MSG_ID_GPS_RAW_INT, 20_000) == mav.MAV_RESULT_ACCEPTED
    a.drain()
    stamps, end = [], time.monotonic() + 1.0
    while time.monotonic() < end:
        m = a.recv("GPS_RAW_INT", 0.2)
        if m is not None:
            stamps.append(m.time_usec)
    # the interval on the autopilot's own clock (a loaded machine delays delivery, not it)
    assert len(stamps) >= 10
    gaps = sorted(b - a for a, b in zip(stamps, stamps[1:]))
    assert gaps[len(gaps) // 2] == pytest.approx(20_000, rel=0.1)
    gps = a.recv("GPS_RAW_INT", 1.0)
    assert gps.fix_type == 3 and gps.satellites_visible >= 6
    assert gps.lat == pytest.approx(473977420, abs=2)
    hud = a.recv("VFR_HUD", 1.0)
    assert hud.alt == pytest.approx(488.0, abs=0.01) and hud.groundspeed == 0.0
    alt = a.recv("ALTITUDE", 1.0)
    assert alt.altitude_amsl == pytest.approx(488.0, abs=0.01)
    assert a.recv("ESTIMATOR_STATUS", 5.0).flags & 1


# --------------------------------------------------------------------- lockstep, frames
STEPS = 10


def _hover(start_sitl, *args: str) -> Lockstep:
    s = start_sitl("--lockstep", "--lockstep-steps", str(STEPS), *args)
    ls = Lockstep(s.api, STEPS)
    ls.offboard(lambda i: _pos(0, 0, -2, 0.0), prestream=5)
    ls.fly(500, lambda i: _pos(0, 0, -2, 0.0))
    return ls


def _pos(n: float, e: float, d: float, yaw: float = math.nan, frame: int = 1,
         mask: int = 0b1001_1111_1000):
    if yaw != yaw:
        mask |= 1024
    return mav.MAVLink_set_position_target_local_ned_message(
        0, SYSID, 1, frame, mask, n, e, d, 0, 0, 0, 0, 0, 0, 0 if yaw != yaw else yaw, 0)


def _vel(vx: float, vy: float, vz: float, frame: int, yaw_rate: float | None = None):
    mask = 0b0000_1100_0111 | 1024 | (2048 if yaw_rate is None else 0)
    return mav.MAVLink_set_position_target_local_ned_message(
        0, SYSID, 1, frame, mask, 0, 0, 0, vx, vy, vz, 0, 0, 0, 0, yaw_rate or 0.0)


def test_body_and_offset_frames_global_setpoints_and_yaw_rate(start_sitl):
    ls = _hover(start_sitl)
    # face east, then BODY_NED forward 1 m/s moves east
    ls.fly(300, lambda i: _pos(0, 0, -2, math.pi / 2))
    assert ls.att.yaw == pytest.approx(math.pi / 2, abs=0.05)
    e0 = ls.pos.y
    ls.fly(200, lambda i: _vel(1.0, 0.0, 0.0, mav.MAV_FRAME_BODY_NED))
    assert ls.pos.vy == pytest.approx(1.0, abs=0.15) and abs(ls.pos.vx) < 0.15
    assert ls.pos.y > e0 + 1.0
    # LOCAL_OFFSET_NED: offsets from where the vehicle is when each arrives (a client steering
    # by offsets to 2 m north of here); read as LOCAL_NED they would pull it to the origin
    x0, y0 = ls.pos.x, ls.pos.y
    assert y0 > 1.0
    ls.fly(800, lambda i: _pos(x0 + 2.0 - ls.pos.x, y0 - ls.pos.y, -2.0 - ls.pos.z,
                               math.pi / 2, frame=mav.MAV_FRAME_LOCAL_OFFSET_NED))
    assert (ls.pos.x, ls.pos.y, ls.pos.z) == pytest.approx((x0 + 2.0, y0, -2.0), abs=0.1)
    # a yaw rate with the yaw ignored turns the heading at that rate (NED: +0.5 rad/s)
    yaw0 = ls.att.yaw
    ls.fly(100, lambda i: _vel(0.0, 0.0, 0.0, mav.MAV_FRAME_LOCAL_NED, yaw_rate=0.5))
    assert math.remainder(ls.att.yaw - yaw0, math.tau) == pytest.approx(0.5, abs=0.15)
    # SET_POSITION_TARGET_GLOBAL_INT, altitude relative to home: 3 m north of home, 4 m up
    lat = int(round((47.397742 + math.degrees(3.0 / 6378137.0)) * 1e7))
    glob = mav.MAVLink_set_position_target_global_int_message(
        0, SYSID, 1, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 0b1101_1111_1000, lat,
        int(8.545594e7), 4.0, 0, 0, 0, 0, 0, 0, 0, 0)
    ls.fly(800, lambda i: glob)
    assert (ls.pos.x, ls.pos.z) == pytest.approx((3.0, -4.0), abs=0.1)


def test_attitude_target_ignored_thrust_is_zero_thrust(start_sitl):
    ls = _hover(start_sitl)
    z0 = ls.pos.z
    no_thrust = mav.MAVLink_set_attitude_target_message(0, SYSID, 1, 7 | 64, [1, 0, 0, 0], 0,
                                                        0, 0, HOVER_THROTTLE)
    ls.fly(50, lambda i: no_thrust)
    assert ls.pos.vz > 1.0 and ls.pos.z > z0 + 0.2  # falls (NED z grows)


def test_attitude_target_yaw_rate_feed_forward(start_sitl):
    ls = _hover(start_sitl)
    # an attitude that turns (yaw setpoint moving at 0.5 rad/s) with its rate as feed-forward
    # follows more closely than without (PX4 mc_att_control's yawspeed feed-forward)
    def run(ff: bool) -> float:
        y0 = ls.att.yaw
        errs = []
        for i in range(150):
            yaw = y0 + 0.5 * 0.01 * (i + 1)
            m = attitude_sp(yaw=yaw)
            if ff:
                m.type_mask = 3  # roll / pitch rates ignored, yaw rate used
                m.body_yaw_rate = 0.5
            ls.fly(1, lambda _i, m=m: m)
            errs.append(abs(math.remainder(ls.att.yaw - yaw, math.tau)))
        return sum(errs[-50:]) / 50

    lag_plain = run(False)
    lag_ff = run(True)
    assert lag_ff < 0.5 * lag_plain


def test_sens_board_offset_turns_the_estimate(start_sitl):
    """SENS_BOARD_X_OFF = 5 deg on a level, aligned board: the estimate is rolled by -5 deg,
    so holding it level rolls the vehicle +5 deg (right): it drifts east, as PX4 would."""
    ls = _hover(start_sitl)
    _set(ls.c, "SENS_BOARD_X_OFF", 5.0)
    ls.fly(1, lambda i: attitude_sp())
    ls.fly(150, lambda i: attitude_sp(thrust=HOVER_THROTTLE / math.cos(math.radians(5))))
    assert ls.att.roll == pytest.approx(0.0, abs=0.01)  # what the autopilot believes
    assert ls.pos.vy > 0.5  # the true vehicle is rolled right
