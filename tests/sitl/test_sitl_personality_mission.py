"""No sockets: the PX4 personality (identity per release, mode table and HEARTBEAT flags,
offboard rule, accepted setpoints, target rule, mission items and RTL as legs), the mission
protocol, the navigator, FTP's NAKs, setpoint frames and the inner-loop details."""

from __future__ import annotations

import math

import pytest
from smc_sitl import ftp
from smc_sitl import setpoints as sps
from smc_sitl.config import load_sitl
from smc_sitl.flight import FlightControl
from smc_sitl.mission import (
    ACCEPTED,
    INVALID_SEQUENCE,
    OPERATION_CANCELLED,
    UNSUPPORTED,
    MissionItem,
    MissionProtocol,
)
from smc_sitl.navigator import Leg, Navigator
from smc_sitl.personalities import make_personality
from smc_sitl.personalities.px4 import (
    HOLD,
    MISSION_MODE,
    OFFBOARD,
    POSCTL,
    PX4,
    RTL,
    Geo,
    NavSpeeds,
    encode_version,
)
from smc_sitl.setpoints import ActuatorSetpoint, AttitudeSetpoint, PositionSetpoint

from smc_offboard.core import frames
from smc_offboard.core.types import VehicleState

NAN = math.nan


@pytest.mark.parametrize(("version", "encoded", "actuator"), [
    ("1.13", 0x010D03FF, True), ("1.14", 0x010E03FF, False), ("1.15", 0x010F04FF, False)])
def test_identity_per_release(version, encoded, actuator):
    p = PX4(version)
    ident = p.identity
    assert ident.flight_sw_version == encoded == encode_version(*p.release)
    assert ident.autopilot == 12
    assert bool(ident.capabilities & 1024) == actuator  # SET_ACTUATOR_TARGET
    assert ident.capabilities & 8192 and ident.capabilities & 4  # MAVLink 2, MISSION_INT
    assert p.accepts(ActuatorSetpoint((0, 0, 0, 0.5))) == actuator
    assert p.accepts(AttitudeSetpoint(None, (0.0, 0.0, 0.0), 0.5))
    with pytest.raises(ValueError, match="1.13"):
        PX4("1.12")
    assert make_personality().version == "1.13"


def test_base_mode_flags_as_heartbeat_hpp():
    p = PX4()
    assert p.base_mode(POSCTL, False, None) == 1 | 16 | 64
    assert p.base_mode(HOLD, True, None) == 1 | 4 | 8 | 16 | 128
    rates = AttitudeSetpoint(None, (0.1, 0.0, 0.0), 0.5)
    att = AttitudeSetpoint((1.0, 0.0, 0.0, 0.0), (NAN, NAN, NAN), 0.5)
    assert p.base_mode(OFFBOARD, True, rates) == 1 | 128  # rates only: no attitude control
    assert p.base_mode(OFFBOARD, True, att) == 1 | 16 | 128
    assert p.base_mode(OFFBOARD, True, ActuatorSetpoint((0, 0, 0, 0))) == 1 | 128


def test_offboard_rule_target_rule_and_modes():
    p = PX4()
    assert not p.offboard_available(5.0, None, 1.0)
    assert p.offboard_available(5.0, 5.0, 1.0) and p.offboard_available(5.99, 5.0, 1.0)
    assert not p.offboard_available(6.0, 5.0, 1.0)
    # evaluate_target_ok: sys 0 only for the two capability requests
    assert p.command_for_us(520, 0, 0, 1, 1) and p.command_for_us(519, 0, 55, 1, 1)
    assert not p.command_for_us(400, 0, 0, 1, 1)
    assert p.command_for_us(400, 1, 0, 1, 1) and not p.command_for_us(400, 1, 2, 1, 1)
    assert p.requested_mode(4, 0) == MISSION_MODE  # AUTO alone: Mission
    assert p.requested_mode(4, 5) == RTL and p.requested_mode(9, 0) is None
    assert p.mode_name(RTL) == "Return"
    # offboard-loss action per release
    assert PX4("1.13").loss_mode(2)[0] == RTL and PX4("1.14").loss_mode(5)[0] == HOLD
    assert PX4("1.14").loss_mode(0)[1] == "landing"


def _item(seq, cmd, lat, lon, alt, p1=0.0, frame=6, mt=0):
    return MissionItem(seq, frame, cmd, 0, 1, p1, 0.0, 0.0, NAN, int(round(lat * 1e7)),
                       int(round(lon * 1e7)), alt, mt)


HOME = Geo(47.0, 8.0, 400.0)
SPEEDS = NavSpeeds(5.0, 3.0, 1.5, 1.5, 0.7, 2.0, 20.0, 10.0, 0.0)


def _enu(lat, lon, alt):
    n, e, d = frames.geodetic_to_ned(lat, lon, alt, HOME.lat_deg, HOME.lon_deg, HOME.alt_m)
    return e, n, -d


def test_mission_items_become_legs_and_rtl_climbs_returns_descends_lands():
    p = PX4()
    lat = HOME.lat_deg + math.degrees(20.0 / frames.EARTH_RADIUS_M)
    items = [_item(0, 22, 0, 0, 5.0), _item(1, 16, lat, HOME.lon_deg, 6.0, p1=2.0),
             _item(2, 19, lat, HOME.lon_deg, 6.0, p1=3.0), _item(3, 21, 0, 0, 0.0)]
    assert all(p.validate_item(i) == ACCEPTED for i in items)
    assert p.validate_item(_item(0, 31000, 0, 0, 0)) == UNSUPPORTED
    legs = p.mission_legs(items, 0, HOME, _enu, SPEEDS, landed=True)
    kinds = [(g.kind, g.tag) for g in legs]
    assert kinds == [("takeoff", 0), ("goto", None), ("loiter", 1), ("goto", None),
                     ("loiter", 2), ("land", 3)]
    assert legs[1].target == pytest.approx((0.0, 20.0, 6.0), abs=0.02)  # degE7: 1.1 cm
    assert legs[2].hold_s == 2.0 and legs[4].hold_s == 3.0
    # on the ground, a first item that is not a take-off is climbed to first
    legs = p.mission_legs(items[1:], 0, HOME, _enu, SPEEDS, landed=True)
    assert legs[0].kind == "takeoff" and legs[0].target[2] == 6.0
    # RTL: climb to RTL_RETURN_ALT (stays higher if above), home, descend, land
    legs = p.rtl_legs_from(5.0, SPEEDS)
    assert [g.kind for g in legs] == ["goto", "goto", "goto", "land"]
    assert legs[0].target[2] == 20.0 and legs[2].target[2] == 10.0
    assert p.rtl_legs_from(30.0, SPEEDS)[0].target[2] == 30.0


def test_navigator_flies_a_leg_at_the_cruise_speed_and_reports():
    nav = Navigator()
    nav.start([Leg("goto", (10.0, 0.0, 5.0), 2.0, tag=7, accept_m=0.5),
               Leg("loiter", hold_s=1.0, tag=8)], (0.0, 0.0, 5.0), 0.0)
    out = nav.update(0.0, 0.01, (0.0, 0.0, 5.0), 0.0, False)
    assert out.vel_enu_m_s[0] == pytest.approx(2.0) and out.pos_enu_m[0] == pytest.approx(0.02)
    assert nav.take_events() == ([7], [])
    t, pos = 0.0, (0.0, 0.0, 5.0)
    while nav.leg is not None and nav.leg.kind == "goto" and t < 10.0:
        t += 0.01
        out = nav.update(t, 0.01, out.pos_enu_m, 0.0, False)  # a vehicle on the carrot
    assert t == pytest.approx(5.0, abs=0.05)  # 10 m at 2 m/s
    assert nav.take_events() == ([8], [7])
    for _ in range(110):
        t += 0.01
        nav.update(t, 0.01, (10.0, 0.0, 5.0), 0.0, False)
    assert nav.finished and nav.take_events() == ([], [8])
    hold = nav.update(t, 0.01, pos, 0.0, False)  # done: holds the last target
    assert hold.pos_enu_m == pytest.approx((10.0, 0.0, 5.0))


def test_mission_protocol_upload_retry_download_clear():
    changed = []
    mp = MissionProtocol(PX4().validate_item, changed.append, retry_s=0.5, retries=2)
    items = [_item(0, 22, 0, 0, 5.0), _item(1, 16, 47.001, 8.0, 5.0)]
    r = mp.count(0, 2, (255, 190), 0.0)
    assert [(x.kind, x.seq) for x in r] == [("REQUEST_INT", 0)]
    assert mp.tick(0.4) == []
    assert [(x.kind, x.seq) for x in mp.tick(0.6)] == [("REQUEST_INT", 0)]
    assert mp.item(items[0], 0.7)[0].seq == 1
    assert mp.item(items[0], 0.8)[0].seq == 1  # a repeat: asked again for the next
    assert mp.item(items[1], 0.9)[0].kind == "ACK" and mp.mission == items and changed == [0]
    assert mp.request_list(0)[0].count == 2
    assert mp.request_item(0, 1)[0].item == items[1]
    assert mp.request_item(0, 5)[0].result == INVALID_SEQUENCE
    # an upload left hanging is given up
    mp.count(0, 3, (255, 190), 10.0)
    mp.tick(10.6)
    mp.tick(11.2)
    assert mp.tick(11.8)[0].result == OPERATION_CANCELLED and mp.mission == items
    assert mp.clear(255)[0].result == ACCEPTED and mp.mission == []


def test_ftp_naks_like_px4():
    r = ftp.decode(ftp.reply(ftp.request(ftp.OPEN_FILE_RO, 41, "/x.json")))
    assert (r["opcode"], r["req_opcode"], r["seq_number"], r["data"]) == (
        ftp.NAK, ftp.OPEN_FILE_RO, 42, bytes((ftp.ERR_FAIL_ERRNO, 2)))
    assert ftp.decode(ftp.reply(ftp.request(ftp.LIST_DIRECTORY)))["data"] == bytes((6,))
    assert ftp.decode(ftp.reply(ftp.request(ftp.RESET_SESSIONS)))["opcode"] == ftp.ACK
    assert ftp.decode(ftp.reply(ftp.request(ftp.READ_FILE)))["data"] == bytes((4,))
    assert ftp.decode(ftp.reply(ftp.request(99)))["data"] == bytes((ftp.ERR_UNKNOWN_COMMAND,))
    assert ftp.reply(b"\x00") is None


def test_setpoint_frames_body_offset_and_global():
    sp = PositionSetpoint((0.0, 2.0, -1.0), (0.0, 1.0, 0.0), (NAN, NAN, NAN), NAN, NAN)
    # decoded as LOCAL_NED: (right, forward, up); facing north (ENU yaw pi/2)
    b = sps.resolve_local(sp, sps.FRAME_BODY_NED, (1.0, 1.0, 3.0), math.pi / 2)
    assert b.vel_enu_m_s == pytest.approx((0.0, 1.0, 0.0))
    assert b.pos_enu_m == pytest.approx((1.0, 3.0, 2.0))
    o = sps.resolve_local(sp, sps.FRAME_LOCAL_OFFSET_NED, (1.0, 1.0, 3.0), 0.0)
    assert o.pos_enu_m == pytest.approx((1.0, 3.0, 2.0)) and o.vel_enu_m_s == sp.vel_enu_m_s
    g = PositionSetpoint((47.0 + math.degrees(5.0 / frames.EARTH_RADIUS_M), 8.0, 405.0),
                         (NAN,) * 3, (NAN,) * 3, NAN, NAN)
    assert sps.resolve_global(g, sps.FRAME_GLOBAL_INT, (47.0, 8.0, 400.0)).pos_enu_m == (
        pytest.approx((0.0, 5.0, 5.0), abs=1e-6))
    assert sps.resolve_global(g, sps.FRAME_GLOBAL_RELATIVE_ALT_INT,
                              (47.0, 8.0, 400.0)).pos_enu_m[2] == 405.0


def test_attitude_thrust_ignored_is_zero_and_yaw_rate_feeds_forward(vehicle):
    fc = FlightControl(load_sitl(), vehicle)
    s = VehicleState(0.0, (0.0, 0.0, 2.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    q = frames.quat_from_euler((0.0, 0.0, 0.0))
    off = OFFBOARD
    cmd = fc.update(off, True, s, AttitudeSetpoint(q, (NAN, NAN, NAN), NAN), 0.002, False)
    assert cmd.thrust_n == 0.0  # PX4 zeroes an ignored thrust
    fc.update(off, True, s, AttitudeSetpoint(q, (NAN, NAN, 0.7), 0.3), 0.002, False)
    assert fc.target.rates_flu_rad_s[2] == pytest.approx(0.7)  # at the reference: the ff
    fc.update(off, True, s, AttitudeSetpoint(q, (NAN, NAN, NAN), 0.3), 0.002, False)
    assert fc.target.rates_flu_rad_s[2] == pytest.approx(0.0)


def test_mpc_thr_hover_scales_the_position_loop(vehicle):
    cfg = load_sitl()
    hover = vehicle.mass_kg * vehicle.gravity_m_s2 / vehicle.max_thrust_n
    s = VehicleState(0.0, (0.0, 0.0, 2.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    sp = PositionSetpoint((0.0, 0.0, 2.0), (NAN,) * 3, (NAN,) * 3, 0.0, NAN)
    at_default = FlightControl(cfg, vehicle).update(OFFBOARD, True, s, sp, 0.002, False)
    assert at_default.thrust_n == pytest.approx(vehicle.mass_kg * vehicle.gravity_m_s2)
    fc = FlightControl(cfg, vehicle)
    fc.configure(cfg, 0.5)  # PX4's usual value: far more than this vehicle's hover
    assert fc.update(OFFBOARD, True, s, sp, 0.002, False).thrust_n == pytest.approx(
        at_default.thrust_n * 0.5 / hover)
