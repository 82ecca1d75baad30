"""PX4 1.14+ personality (``--px4-version 1.15``) against PX4's own rules, through the wire
(pymavlink parsing what the SITL sends), lockstep where time matters; and the pure pieces it is
built of (land detector, yaw weight, airmode-off allocator) against PX4's closed forms.

Sources: commander ``UserModeIntention.cpp`` (any mode while disarmed), ``Commander::arm``
("Arming denied: Resolve system health failures first"), ``modeCheck.cpp`` /
``mode_requirements.cpp`` (offboard signal, manual control, prevent arming), ``Commander::disarm``
(landed or maybe landed), ``MulticopterLandDetector.cpp``, ``AttitudeControl.cpp`` (yaw weight),
``ControlAllocationSequentialDesaturation.cpp`` (airmode off), ``mc_rate_control`` (an ignored
rate holds the measured one); the shared 1.15 SIH ULogs for the z origin and the stage times.
"""

from __future__ import annotations

import math

import pytest
from sitl_client import HOVER_THROTTLE, SYSID, Client, attitude_sp, mav, position_sp
from smc_sitl.land_detector import LandDetector, LandInputs
from smc_sitl.personalities.px4 import allocate_airmode_off

from smc_offboard.core.frames import geodetic_to_ned
from smc_offboard.core.params import PARAMS_DIR, load_gains, load_vehicle
from smc_offboard.core.types import Command

pytestmark = pytest.mark.loopback

#: PX4's text; one STATUSTEXT carries its first 50 characters (PX4 sends the "t" in a chunk).
RESOLVE = "Arming denied: Resolve system health failures first"[:50]
OFFBOARD, POSCTL, AUTO = 6, 3, 4
LOITER, LAND = 3, 6
EXT_STATE = mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE
HIL = mav.MAVLINK_MSG_ID_HIL_STATE_QUATERNION
GPOS = mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT


def _texts(c: Client, timeout: float = 1.0) -> list[str]:
    out: list[str] = []
    while True:
        m = c.recv("STATUSTEXT", timeout if not out else 0.3)
        if m is None:
            return out
        out.append(m.text)


def _set(c: Client, name: str, value: float):
    c.conn.mav.param_set_send(SYSID, 1, name.encode(), value, mav.MAV_PARAM_TYPE_REAL32)
    return c.recv("PARAM_VALUE", 5.0, lambda m: m.param_id == name)


def _custom_main(hb) -> int:
    return (hb.custom_mode >> 16) & 0xFF


# ----------------------------------------------------------------------------- commander
def test_disarmed_takes_any_mode_and_arming_checks_its_requirements(start_sitl):
    s = start_sitl("--px4-version", "1.15")
    g = s.gcs
    # boots in Hold (AUTO.LOITER), as PX4 1.15 SIH without RC, and says it can arm
    hb = g.recv("HEARTBEAT", 3.0)
    assert (_custom_main(hb), hb.custom_mode >> 24) == (AUTO, LOITER)
    st = g.recv("SYS_STATUS", 5.0)
    assert st.onboard_control_sensors_health & mav.MAV_SYS_STATUS_PREARM_CHECK
    # OFFBOARD with no setpoint at all: taken while disarmed ...
    assert g.set_mode(OFFBOARD) == mav.MAV_RESULT_ACCEPTED
    assert _custom_main(g.recv("HEARTBEAT", 3.0, lambda m: _custom_main(m) == OFFBOARD)) == 6
    # ... and refused at arming, as PX4 says it
    g.drain()
    assert g.arm() == mav.MAV_RESULT_TEMPORARILY_REJECTED
    said = _texts(g)
    assert RESOLVE in said and "Preflight Fail: No offboard signal" in said
    # Position needs manual control, which there is none of; Land prevents arming
    for main, sub, why in ((POSCTL, 0, "No manual control input"),
                           (AUTO, LAND, "Mode not suitable for arming")):
        assert g.set_mode(main, sub) == mav.MAV_RESULT_ACCEPTED
        g.drain()
        assert g.arm() == mav.MAV_RESULT_TEMPORARILY_REJECTED
        assert f"Preflight Fail: {why}" in _texts(g)
    # Manual itself is taken while disarmed (1.13 calls it unsupported)
    assert g.set_mode(1) == mav.MAV_RESULT_ACCEPTED
    # an AUTO mode arms
    assert g.set_mode(AUTO, LOITER) == mav.MAV_RESULT_ACCEPTED
    assert g.arm() == mav.MAV_RESULT_ACCEPTED
    # armed, a mode that cannot run is refused: Position (no RC), Offboard (no setpoint)
    assert g.set_mode(POSCTL) == mav.MAV_RESULT_TEMPORARILY_REJECTED
    assert g.set_mode(OFFBOARD) == mav.MAV_RESULT_TEMPORARILY_REJECTED
    # on the ground at idle the land detector says landed: a normal disarm is taken
    assert g.arm(False) == mav.MAV_RESULT_ACCEPTED


def test_body_rates_without_roll_and_pitch_are_no_offboard_signal(start_sitl):
    g = start_sitl("--px4-version", "1.15").gcs
    yaw_only = mav.MAVLink_set_attitude_target_message(0, SYSID, 1, 128 | 1 | 2, [1, 0, 0, 0],
                                                       0.0, 0.0, 0.3, 0.5)
    g.stream(yaw_only, 0.3, 0.02)
    assert g.set_mode(OFFBOARD) == mav.MAV_RESULT_ACCEPTED
    assert g.arm() == mav.MAV_RESULT_TEMPORARILY_REJECTED  # PX4 published nothing
    g.send(attitude_sp(rates=(0.0, 0.0, 0.3)))
    assert g.arm() == mav.MAV_RESULT_ACCEPTED


def test_px4_1_13_keeps_refusing_the_mode_change_and_arms_in_position(start_sitl):
    g = start_sitl().gcs
    assert _custom_main(g.recv("HEARTBEAT", 3.0)) == POSCTL
    assert g.set_mode(OFFBOARD) == mav.MAV_RESULT_TEMPORARILY_REJECTED
    assert g.set_mode(1) == mav.MAV_RESULT_UNSUPPORTED
    assert g.arm() == mav.MAV_RESULT_ACCEPTED  # Position, no RC: 1.13 here arms (kept)


def test_param_set_non_finite_or_out_of_range_is_never_stored(start_sitl):
    a = start_sitl("--px4-version", "1.15").api
    for name, bad in (("COM_OF_LOSS_T", -math.inf), ("COM_OF_LOSS_T", math.nan),
                      ("COM_OF_LOSS_T", math.inf), ("COM_OF_LOSS_T", 1e9),
                      ("LNDMC_TRIG_TIME", math.inf), ("LNDMC_TRIG_TIME", 0.0),
                      ("SIM_LPOS_Z0", math.nan), ("MC_YAW_WEIGHT", 2.0)):
        a.conn.mav.param_request_read_send(SYSID, 1, name.encode(), -1)
        old = a.recv("PARAM_VALUE", 5.0, lambda m, n=name: m.param_id == n).param_value
        echo = _set(a, name, bad)
        assert echo.param_value == old and math.isfinite(echo.param_value)


# --------------------------------------------------------------------- lockstep flights
class Stepper:
    """Lockstep driver that keeps every message of each tick (PX4's streams in sim time)."""

    def __init__(self, c: Client, period_ms: int = 10) -> None:
        self.c = c
        self.t = 0.0
        self.dt = period_ms / 1000.0
        self.last: dict[str, object] = {}
        self.texts: list[tuple[float, str]] = []
        for mid, ms in ((mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, period_ms), (EXT_STATE, 50),
                        (HIL, 50), (GPOS, 50)):
            assert c.set_interval(mid, ms * 1000) == mav.MAV_RESULT_ACCEPTED

    def tick(self, sp) -> None:
        self.c.send(sp)
        while True:
            m = self.c.recv(["LOCAL_POSITION_NED", "EXTENDED_SYS_STATE", "HIL_STATE_QUATERNION",
                             "GLOBAL_POSITION_INT", "HEARTBEAT", "STATUSTEXT", "ATTITUDE",
                             "SERVO_OUTPUT_RAW"], 5.0)
            assert m is not None, "lockstep SITL stopped answering"
            kind = m.get_type()
            self.last[kind] = m
            if kind == "STATUSTEXT":
                self.texts.append((self.t, m.text))
            if kind == "LOCAL_POSITION_NED":
                self.t += self.dt
                return

    def fly(self, seconds: float, sp) -> None:
        for _ in range(int(round(seconds / self.dt))):
            self.tick(sp)

    @property
    def height(self) -> float:
        """True height above the ground (HIL_STATE_QUATERNION alt, the spawn's AMSL = 0 m)."""
        return self.last["HIL_STATE_QUATERNION"].alt / 1000.0 - self.ground  # type: ignore

    ground = 0.0


def _lockstep(start_sitl, *args: str) -> tuple:
    s = start_sitl("--px4-version", "1.15", "--lockstep", "--lockstep-steps", "10", *args)
    st = Stepper(s.api)
    st.fly(0.1, attitude_sp(thrust=0.0))
    st.ground = st.last["HIL_STATE_QUATERNION"].alt / 1000.0
    return s, st


def test_land_detector_gates_disarm_then_disarms_by_itself(start_sitl):
    s, st = _lockstep(start_sitl)
    a = s.api
    assert a.set_mode(OFFBOARD) == mav.MAV_RESULT_ACCEPTED
    assert a.arm() == mav.MAV_RESULT_ACCEPTED
    st.fly(0.5, attitude_sp(thrust=1.3 * HOVER_THROTTLE))  # climb
    assert st.height > 0.2
    assert st.last["EXTENDED_SYS_STATE"].landed_state == mav.MAV_LANDED_STATE_IN_AIR
    a.drain()
    assert a.arm(False) == mav.MAV_RESULT_TEMPORARILY_REJECTED  # flying
    st.fly(2.5, attitude_sp(thrust=0.8 * HOVER_THROTTLE))       # sink back onto the ground
    assert st.height < 0.05
    # on the ground, thrust above MPC_THR_MIN + 0.3 (hover - MPC_THR_MIN): still "flying"
    st.fly(1.0, attitude_sp(thrust=0.8 * HOVER_THROTTLE))
    assert a.arm(False) == mav.MAV_RESULT_TEMPORARILY_REJECTED
    assert st.last["EXTENDED_SYS_STATE"].landed_state == mav.MAV_LANDED_STATE_IN_AIR
    # thrust cut: ground contact after LNDMC_TRIG_TIME (1 s per stage, SIH), maybe landed
    # after 2 s (disarm allowed from then), landed after 3 s; COM_DISARM_LAND later it disarms
    t_cut = st.t
    st.fly(1.5, attitude_sp(thrust=0.0))
    assert a.arm(False) == mav.MAV_RESULT_TEMPORARILY_REJECTED
    landed_at = None
    while st.t < t_cut + 3.3:
        st.tick(attitude_sp(thrust=0.0))
        if landed_at is None and (st.last["EXTENDED_SYS_STATE"].landed_state
                                  == mav.MAV_LANDED_STATE_ON_GROUND):
            landed_at = st.t
    assert landed_at is not None and 2.9 <= landed_at - t_cut <= 3.15
    a.conn.mav.param_request_read_send(SYSID, 1, b"COM_DISARM_LAND", -1)
    wait = a.recv("PARAM_VALUE", 5.0, lambda m: m.param_id == "COM_DISARM_LAND").param_value
    assert not any(t == "Disarmed by landing" for _, t in st.texts)
    st.fly(wait + 1.2, attitude_sp(thrust=0.0))  # (HEARTBEAT is 1 Hz)
    disarmed_at = [t for t, text in st.texts if text == "Disarmed by landing"]
    assert len(disarmed_at) == 1 and abs(disarmed_at[0] - landed_at - wait) < 0.1  # 50 ms stream
    hb = st.last["HEARTBEAT"]
    assert not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
    # disarmed: back in the mode chosen before (Offboard)
    assert _custom_main(hb) == OFFBOARD


def test_disarm_accepted_once_maybe_landed(start_sitl):
    s, st = _lockstep(start_sitl)
    a = s.api
    assert a.set_mode(OFFBOARD) == mav.MAV_RESULT_ACCEPTED
    assert a.arm() == mav.MAV_RESULT_ACCEPTED
    st.fly(0.3, attitude_sp(thrust=0.8 * HOVER_THROTTLE))  # "flying" on the ground
    st.fly(1.9, attitude_sp(thrust=0.0))
    assert a.arm(False) == mav.MAV_RESULT_TEMPORARILY_REJECTED
    st.fly(0.2, attitude_sp(thrust=0.0))
    assert a.arm(False) == mav.MAV_RESULT_ACCEPTED


def test_local_z_origin_is_off_the_ground_and_home_is_where_it_armed(start_sitl):
    s, st = _lockstep(start_sitl)
    a = s.api
    z_boot = st.last["LOCAL_POSITION_NED"].z
    st.fly(2.0, attitude_sp(thrust=0.0))
    z_armed = st.last["LOCAL_POSITION_NED"].z
    # SIM_LPOS_Z0 = 1.85 m below the origin at boot (the 1.15 SIH log's value), drifting at
    # SIM_LPOS_ZDRIFT 0.02 m/s while disarmed; the truth stays on the ground
    assert z_boot == pytest.approx(1.85, abs=0.01)
    assert z_armed - z_boot == pytest.approx(0.04, abs=0.005)
    assert st.height == pytest.approx(0.0, abs=0.01)
    # the EKF's origin altitude is off by SIM_LPOS_Z0 as well, so its AMSL altitude is off by
    # the drift only
    g = st.last["GLOBAL_POSITION_INT"]
    assert g.alt / 1000.0 == pytest.approx(st.ground - (z_armed - z_boot), abs=0.002)
    # armed: home is here (HOME_POSITION z = local z now), relative_alt 0
    target = z_armed - 1.5  # 1.5 m above where it arms, in the EKF's local frame
    sp = position_sp(0.0, 0.0, target)
    st.fly(0.1, sp)
    assert a.set_mode(OFFBOARD) == mav.MAV_RESULT_ACCEPTED
    assert a.arm() == mav.MAV_RESULT_ACCEPTED
    assert a.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_HOME_POSITION) == 0
    home = a.recv("HOME_POSITION", 3.0)
    assert home.z == pytest.approx(z_armed, abs=0.01)
    assert home.altitude / 1000.0 == pytest.approx(st.ground - (z_armed - z_boot), abs=0.01)
    st.fly(8.0, sp)
    lp, g = st.last["LOCAL_POSITION_NED"], st.last["GLOBAL_POSITION_INT"]
    # the local setpoint was flown in the local frame: 1.5 m above the ground
    assert st.height == pytest.approx(1.5, abs=0.1)
    assert lp.z == pytest.approx(target, abs=0.1)
    assert g.relative_alt / 1000.0 == pytest.approx(st.height, abs=0.02)
    assert home.z - lp.z == pytest.approx(g.relative_alt / 1000.0, abs=0.01)
    # HIL_STATE_QUATERNION is the truth, untouched by the origin; taken about home (as a
    # client maps it into the local frame) it lands within the drift of the local z
    hil = st.last["HIL_STATE_QUATERNION"]
    assert hil.alt / 1000.0 - st.ground == pytest.approx(st.height, abs=1e-9)
    _, _, d = geodetic_to_ned(hil.lat * 1e-7, hil.lon * 1e-7, hil.alt * 1e-3,
                              home.latitude * 1e-7, home.longitude * 1e-7, home.altitude * 1e-3)
    assert d + home.z == pytest.approx(lp.z, abs=(z_armed - z_boot) + 0.02)


def test_z_origin_zero_is_the_old_ground_origin(start_sitl):
    s, st = _lockstep(start_sitl)
    for name in ("SIM_LPOS_Z0", "SIM_LPOS_ZDRIFT"):
        assert _set(s.api, name, 0.0).param_value == 0.0
    st.fly(1.0, attitude_sp(thrust=0.0))
    assert st.last["LOCAL_POSITION_NED"].z == pytest.approx(0.0, abs=1e-6)
    assert st.last["GLOBAL_POSITION_INT"].relative_alt == 0


def test_zero_thrust_stops_every_rotor_and_ignored_rate_holds_the_measured_one(start_sitl):
    # airborne at hover (held until OFFBOARD), PX4 1.15
    s = start_sitl("--px4-version", "1.15", "--lockstep", "--lockstep-steps", "10",
                   "--scenario", "s1", "--spawn", "scenario")
    a = s.api
    st = Stepper(a)
    assert a.set_interval(mav.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW, 10_000) == 0
    spin = mav.MAVLink_set_attitude_target_message(0, SYSID, 1, 128, [1, 0, 0, 0], 0.0, 0.0,
                                                   0.6, HOVER_THROTTLE)
    st.fly(0.1, spin)
    assert a.set_mode(OFFBOARD) == mav.MAV_RESULT_ACCEPTED
    st.fly(1.0, spin)
    assert a.set_interval(mav.MAVLINK_MSG_ID_ATTITUDE, 10_000) == 0
    st.fly(0.05, spin)
    att = st.last["ATTITUDE"]
    assert att.yawspeed == pytest.approx(0.6, abs=0.05)
    # yaw rate ignored (type_mask 4): PX4's rate controller takes the measured rate as the
    # setpoint, so the vehicle keeps turning (1.13 here would brake it to 0)
    free = mav.MAVLink_set_attitude_target_message(0, SYSID, 1, 128 | 4, [1, 0, 0, 0], 0.0,
                                                   0.0, 0.0, HOVER_THROTTLE)
    st.fly(0.5, free)
    assert st.last["ATTITUDE"].yawspeed > 0.4
    # zero collective: all four motors stop, whatever torque is asked for (MC_AIRMODE 0)
    kick = mav.MAVLink_set_attitude_target_message(0, SYSID, 1, 128, [1, 0, 0, 0], 3.0, 0.0,
                                                   0.0, 0.0)
    st.fly(0.3, kick)
    servo = st.last["SERVO_OUTPUT_RAW"]
    pwm = (servo.servo1_raw, servo.servo2_raw, servo.servo3_raw, servo.servo4_raw)
    assert max(pwm) <= 1010, pwm  # rotor speed within 1 % of zero (motor lag)


def test_sih_vehicle_takes_off_and_holds_above_home(start_sitl):
    s, st = _lockstep(start_sitl, "--vehicle", "px4-sihsim-quadx")
    a = s.api
    for name, want in (("SIM_MASS", 1.0), ("MPC_THR_HOVER", 0.4903)):
        a.conn.mav.param_request_read_send(SYSID, 1, name.encode(), -1)
        got = a.recv("PARAM_VALUE", 5.0, lambda m, n=name: m.param_id == n).param_value
        assert got == pytest.approx(want, abs=1e-4)
    z0 = st.last["LOCAL_POSITION_NED"].z
    sp = position_sp(0.0, 0.0, z0 - 1.0)
    st.fly(0.1, sp)
    assert a.set_mode(OFFBOARD) == mav.MAV_RESULT_ACCEPTED
    assert a.arm() == mav.MAV_RESULT_ACCEPTED
    st.fly(6.0, sp)
    assert st.height == pytest.approx(1.0, abs=0.05)
    assert st.last["GLOBAL_POSITION_INT"].relative_alt / 1000.0 == pytest.approx(1.0, abs=0.05)


# ------------------------------------------------------------------------------- pure parts
def _ground(thrust: float, armed: bool = True) -> LandInputs:
    return LandInputs(armed, thrust, 0.0, 0.0, 0.0, 9.81, False)


def test_land_detector_stage_times_and_take_off():
    ld = LandDetector()  # LNDMC_TRIG_TIME 1 s, factor 3 (SIH): 1 s per stage
    t, dt = 0.0, 0.002
    assert ld.update(t, _ground(0.0))                     # armed, on the ground: still landed
    t += dt
    assert not ld.update(t, _ground(0.3))                 # thrust above MANTHR_MIN + 0.01 and
    assert not ld.maybe_landed and not ld.ground_contact  # the low-thrust line: leaves at once
    seen: dict[str, float] = {}
    while t < 4.0:
        t += dt
        ld.update(t, _ground(0.0))
        for name in ("ground_contact", "maybe_landed", "landed"):
            if getattr(ld, name) and name not in seen:
                seen[name] = t - 0.002
    assert seen["ground_contact"] == pytest.approx(1.0, abs=0.005)
    assert seen["maybe_landed"] == pytest.approx(2.0, abs=0.005)
    assert seen["landed"] == pytest.approx(3.0, abs=0.005)
    # moving vertically faster than LNDMC_Z_VEL_MAX x 2.5 (landed) is flying again
    ld.update(t + dt, LandInputs(True, 0.0, -0.7, 0.0, 0.0, 9.81, False))
    assert not ld.ground_contact and not ld.landed


def test_land_detector_in_a_climb_rate_mode_needs_a_descent():
    ld = LandDetector()
    t = 0.0
    hover = LandInputs(True, 0.5, 0.0, 0.0, 0.0, 9.81, True)
    ld.update(t, hover)
    for _ in range(2000):  # low thrust, still, but no descent commanded: no ground contact
        t += 0.002
        ld.update(t, LandInputs(True, 0.15, 0.0, 0.0, 0.0, 9.81, True, 0.0))
    assert not ld.ground_contact
    for _ in range(600):   # AUTO.LAND's descent (vz setpoint 0.7 m/s down)
        t += 0.002
        ld.update(t, LandInputs(True, 0.15, 0.0, 0.0, 0.0, 9.81, True, 0.7))
    assert ld.ground_contact


def test_yaw_weight_is_pxs_reduced_attitude():
    from smc_offboard.autopilots.px4_cascade import AttitudeControl
    from smc_offboard.core.frames import quat_from_euler

    g = load_gains("px4_cascade", PARAMS_DIR).attitude
    full, weighted = AttitudeControl(g), AttitudeControl(g, 0.4)
    level = quat_from_euler((0.0, 0.0, 0.0))
    # a pure yaw error e: (K_yaw / w) * 2 sin(w e / 2) about z
    e = 0.3
    r = weighted.update(level, quat_from_euler((0.0, 0.0, e)))
    assert r[2] == pytest.approx(g.yaw_p / 0.4 * 2 * math.sin(0.4 * e / 2), rel=1e-9)
    assert r[0] == pytest.approx(0.0, abs=1e-12) and r[1] == pytest.approx(0.0, abs=1e-12)
    # a pure tilt error is not weighted at all
    tilt = quat_from_euler((0.2, 0.0, 0.0))
    assert weighted.update(level, tilt) == pytest.approx(full.update(level, tilt), abs=1e-12)
    # tilt + yaw, weight ~0: roll-pitch rates are the P of the shortest tilt alone,
    # K 2 sin(a / 2) about z x z_d (a the angle between the body z axes); the full
    # quaternion error mixes the yaw into them
    from smc_offboard.core.frames import quat_rotate

    both = quat_from_euler((0.3, 0.0, 1.5))
    zd = quat_rotate(both, (0.0, 0.0, 1.0))
    a = math.acos(zd[2])
    axis = (-zd[1] / math.sin(a), zd[0] / math.sin(a))  # (0, 0, 1) x z_d, normalised
    tilt_first = AttitudeControl(g, 1e-3).update(level, both)
    want = (g.roll_p * 2 * math.sin(a / 2) * axis[0], g.pitch_p * 2 * math.sin(a / 2) * axis[1])
    assert tilt_first[:2] == pytest.approx(want, abs=0.01)
    assert math.dist(full.update(level, both)[:2], want) > 0.5
    # the yaw-rate feed-forward goes in before the limit (MC_YAWRATE_MAX)
    lim = math.radians(g.yawrate_max_deg_s)
    assert weighted.update(level, level, 10.0)[2] == pytest.approx(lim)


def test_airmode_off_allocator():
    v = load_vehicle(PARAMS_DIR, "px4-sihsim-quadx")
    zero = allocate_airmode_off(Command(0.0, (0.5, -0.5, 0.05)), v)
    assert zero.thrust_n == 0.0 and zero.torque_flu_nm == (0.0, 0.0, 0.0)
    low = allocate_airmode_off(Command(2.0, (1.0, 0.0, 0.0)), v)  # 0.5 N a rotor
    # roll cut to what keeps the right rotor at 0: tau_x = l (T_left - T_right) = 0.4 * 1 N
    assert low.thrust_n == pytest.approx(2.0)
    assert low.torque_flu_nm[0] == pytest.approx(0.4 * 1.0)
    fine = Command(10.0, (0.2, -0.1, 0.01))
    assert allocate_airmode_off(fine, v).torque_flu_nm == pytest.approx(fine.torque_flu_nm)
    high = allocate_airmode_off(Command(19.0, (1.0, 0.0, 0.0)), v)  # lowered, roll kept
    assert high.thrust_n < 19.0 and high.torque_flu_nm[0] == pytest.approx(1.0)


def test_sihsim_vehicle_file_is_pxs_sih_airframe():
    v = load_vehicle(PARAMS_DIR, "px4-sihsim-quadx")
    assert v.mass_kg == 1.0 and v.max_thrust_n == pytest.approx(20.0)
    assert v.mass_kg * v.gravity_m_s2 / v.max_thrust_n == pytest.approx(0.49, abs=0.01)
    assert (v.ixx_kg_m2, v.iyy_kg_m2, v.izz_kg_m2) == (0.025, 0.025, 0.030)
    assert 4 * v.drag_coeff_nm_s2 * v.omega_max_rad_s ** 2 == pytest.approx(0.4)  # 4 SIH_Q_MAX

