"""The vehicle: commander, navigator, flight control and plant on the estimate.

Per :meth:`Vehicle.step` (one plant period): setpoints that have come through the link,
commander update, inner loops (every ``SIM_CTRL_DEC`` steps, actuator setpoints every step) on
the estimate, plant step, the estimator's output of the new instant. The navigator's modes fly
legs (:mod:`smc_sitl.navigator`) from the mission store (:mod:`smc_sitl.mission`); what is PX4
1.14+'s own (land detector, EKF origin, allocator) is asked of the personality. The vehicle
publishes mission progress through :attr:`Vehicle.publish` (the MAVLink service's broadcast).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

from smc_offboard.core import frames
from smc_offboard.core.params import VehicleParams
from smc_offboard.core.types import Command, VehicleState
from smc_sitl import setpoints as sps
from smc_sitl.autopilot import Commander, MainMode
from smc_sitl.clock import SimClock
from smc_sitl.conditions import SitlConditions
from smc_sitl.config import ParamTable, SitlConfig
from smc_sitl.flight import FlightControl
from smc_sitl.land_detector import LandDetectorParams, LandInputs
from smc_sitl.mavlink_dialect import Message
from smc_sitl.mavlink_encode import encode_mission_current, encode_mission_item_reached
from smc_sitl.mission import MissionProtocol
from smc_sitl.navigator import Leg, Navigator
from smc_sitl.personalities import px4
from smc_sitl.personalities.px4 import PX4, Geo, NavSpeeds
from smc_sitl.plant import Plant
from smc_sitl.setpoints import ActuatorSetpoint, PositionSetpoint, Setpoint
from smc_sitl.status import Event, Severity

#: MAV_BATTERY_CHARGE_STATE
BATTERY_OK, BATTERY_LOW, BATTERY_CRITICAL, BATTERY_EMERGENCY = 1, 2, 3, 4
#: MISSION_STATE
MISSION_STATE_NONE, MISSION_STATE_NOT_STARTED, MISSION_STATE_ACTIVE = 1, 2, 3
MISSION_STATE_COMPLETE = 5
#: HOME_POSITION as the vehicle keeps it: lat, lon (deg), alt AMSL (m), local x, y, z NED (m).
HomePosition = tuple[float, float, float, float, float, float]


def hover_throttle(real: VehicleParams) -> float:
    """MPC_THR_HOVER's default: the real vehicle's hover throttle (as PX4's hover-thrust
    estimator finds it)."""
    return round(real.mass_kg * real.gravity_m_s2 / real.max_thrust_n, 4)


class Vehicle:
    """Commander, navigator, flight control and plant; :meth:`step` once per plant period."""

    def __init__(self, cfg: SitlConfig, model: VehicleParams, personality: PX4,
                 clock: SimClock, cond: SitlConditions, plant: Plant, commander: Commander,
                 flight: FlightControl, params: ParamTable) -> None:
        self.cfg = cfg
        #: The vehicle model the controller assumes (the plant flies its own).
        self.model = model
        self.personality = personality
        self.clock, self.cond, self.plant = clock, cond, plant
        self.commander, self.flight, self.params = commander, flight, params
        self.hover_default = hover_throttle(plant.vehicle)
        #: Where mission progress goes out (MISSION_CURRENT, MISSION_ITEM_REACHED).
        self.publish: Callable[[Message], None] = lambda _msg: None
        self.nav = Navigator()
        self._nav_mode: tuple[MainMode, px4.AutoSub] | None = None
        self._nav_active = False
        self.mission = MissionProtocol(personality.validate_item, self._mission_changed)
        self.mission_state = MISSION_STATE_NONE
        self._speed_override: float | None = None
        self.battery_state = BATTERY_OK
        self.setpoint: Setpoint | None = None
        self.command = Command(0.0, (0.0, 0.0, 0.0))
        self.consumed_mah = 0.0
        self.plant_error: str | None = None
        self.home = Geo(cfg.home.lat_deg, cfg.home.lon_deg, cfg.home.alt_m)
        #: MAV_SYS_STATUS_SENSOR bits of uncalibrated sensors; the board rotation (None: none).
        self.sensors_unhealthy = 0
        self.board_q: frames.Quat | None = None
        self.apply_extra_params()
        #: PX4 1.14+: seconds disarmed on the ground (the EKF's z origin drifts meanwhile),
        #: and HOME_POSITION, set at boot and on arming.
        self._drift_s = 0.0
        self._armed_before = commander.armed
        self.home_position: HomePosition | None = (
            self.here() if personality.health_checks else None)

    # ------------------------------------------------------------------------------- step
    def step(self) -> None:
        """One plant period (what comes after it, streams and events, is the service's)."""
        c, t = self.commander, self.clock.t_s
        line = self.cond.setpoints
        if not line.instant:
            arrived = line.receive(t)
            if arrived is not None:
                self.setpoint = arrived
                c.on_setpoint(t)
        landed = self.plant.on_ground
        dec = self.cfg.rates.inner_loop_decimation
        control = self.clock.steps % dec == 0
        if control:
            if c.land_detector is not None:
                self._detect_land(t, c.main)
            c.update(t, landed)
            if c.main == MainMode.OFFBOARD and (self.plant.pinned
                                                or self.plant.scenario_t_s is None):
                self.plant.release()
        sp = self.setpoint
        if isinstance(sp, ActuatorSetpoint) and c.main == MainMode.OFFBOARD and c.armed:
            self.command = self.flight.direct(sp)  # every step: straight to the mixer
        elif control:
            est = self.board(self.cond.estimate(t, self.plant.x))
            self._navigate(t, est, self.cfg.rates.dt_s * dec, landed)
            self.command = self.flight.update(c.mode, c.armed, est, sp,
                                              self.cfg.rates.dt_s * dec, landed)
            if self.flight.takeoff_done:
                c.takeoff_complete()
        self._step_plant()

    def _step_plant(self) -> None:
        """The plant through the allocator, the clock, the estimator, the battery drain."""
        cmd = self.command
        if self.personality.health_checks:  # PX4 1.14+ SIH's allocator (MC_AIRMODE 0)
            cmd = px4.allocate_airmode_off(cmd, self.model)
        try:
            self.plant.step(cmd)
        except FloatingPointError as exc:  # keep serving; report once
            if self.plant_error is None:
                self.plant_error = str(exc)
                self.commander.events.append(Event(Severity.EMERGENCY,
                                                   "Simulation diverged; plant frozen"))
            self.plant.pinned = True
        self.clock.advance()
        if self.personality.health_checks:
            self._ekf_origin(self.plant.dt_s)
        self.cond.sense(self.clock.t_us, self.plant.x)
        current = self.cfg.battery.drain_a_per_n * self.plant.input.thrust_n
        self.consumed_mah += current * self.plant.dt_s / 3.6

    def take_setpoint(self, sp: Setpoint) -> None:
        """A setpoint acted on at once (no link conditions)."""
        self.setpoint = sp
        self.commander.setpoint = sp
        self.commander.on_setpoint(self.clock.t_s)

    def local_setpoint(self, sp: Setpoint, frame: int) -> Setpoint:
        """A position setpoint in another frame made local, now (``setpoints.resolve_*``)."""
        if isinstance(sp, PositionSetpoint) and frame == sps.FRAME_LOCAL_NED and (
                self.lpos_z_offset):  # z in the EKF's local frame (PX4 1.14+: not the ground)
            x, y, z = sp.pos_enu_m
            return dataclasses.replace(sp, pos_enu_m=(x, y, z + self.lpos_z_offset))
        if not isinstance(sp, PositionSetpoint) or frame == sps.FRAME_LOCAL_NED:
            return sp
        if frame in sps.GLOBAL_FRAMES:
            h = self.home
            return sps.resolve_global(sp, frame, (h.lat_deg, h.lon_deg, h.alt_m))
        s = self.cond.estimate(self.clock.t_s, self.plant.x)
        return sps.resolve_local(sp, frame, s.pos_enu_m, s.euler_rad[2])

    def reconfigure(self, cfg: SitlConfig) -> None:
        """A PARAM_SET took: the loops and the personality's parameters from ``cfg``."""
        self.cfg = cfg
        self.commander.cfg = cfg
        self.flight.configure(cfg)
        self.apply_extra_params()

    # -------------------------------------------------------------------------- navigator
    def nav_speeds(self) -> NavSpeeds:
        """The navigator's speeds and heights, from the parameters (and DO_CHANGE_SPEED)."""
        g = self.params.get
        cm, pos = self.cfg.commander, self.cfg.position
        cruise = self._speed_override or float(g("MPC_XY_CRUISE") or 5.0)
        return NavSpeeds(min(cruise, pos.xy_vel_max_m_s), pos.z_vel_max_up_m_s,
                         pos.z_vel_max_dn_m_s, cm.takeoff_speed_m_s, cm.land_speed_m_s,
                         float(g("NAV_ACC_RAD") or 2.0), float(g("RTL_RETURN_ALT") or 0.0),
                         float(g("RTL_DESCEND_ALT") or 0.0), float(g("RTL_LAND_DELAY") or 0.0))

    def enu_of(self, lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
        """A geodetic position in the local frame about home (ENU)."""
        n, e, d = frames.geodetic_to_ned(lat_deg, lon_deg, alt_m, self.home.lat_deg,
                                         self.home.lon_deg, self.home.alt_m)
        return e, n, -d

    def start_legs(self, legs: list[Leg], est: VehicleState | None = None) -> None:
        """Fly ``legs`` from where the vehicle is (the navigator's modes)."""
        s = est or self.cond.estimate(self.clock.t_s, self.plant.x)
        self.nav.start(legs, s.pos_enu_m, s.euler_rad[2])
        self._nav_active = True
        self._nav_mode = self.commander.mode

    def set_cruise_speed(self, speed: float | None) -> None:
        """DO_CHANGE_SPEED: the speed of the navigator's legs from now on (None: the
        default, MPC_XY_CRUISE)."""
        self._speed_override = speed
        self.nav.set_speed(self.nav_speeds().cruise)

    def _navigate(self, t: float, est: VehicleState, dt: float, landed: bool) -> None:
        """Start the legs of a mode on entering it; the navigator's setpoint for the loops."""
        c = self.commander
        mode = c.mode
        if mode != self._nav_mode:
            self._nav_mode = mode
            self._nav_active = False
            sp = self.nav_speeds()
            if mode == px4.RTL:
                self.start_legs(self.personality.rtl_legs_from(est.pos_enu_m[2], sp), est)
            elif mode == px4.MISSION_MODE:
                self.start_legs(self.personality.mission_legs(
                    self.mission.mission, self.mission.current, self.home, self.enu_of, sp,
                    landed), est)
                self.mission_state = MISSION_STATE_ACTIVE
            if mode != px4.MISSION_MODE and self.mission_state == MISSION_STATE_ACTIVE:
                self.mission_state = MISSION_STATE_NOT_STARTED
        if self._nav_active and mode in px4.NAV_MODES and c.armed:
            self.flight.nav_out = self.nav.update(t, dt, est.pos_enu_m, est.euler_rad[2], landed)
            self._nav_events()
        else:
            self.flight.nav_out = None

    def _nav_events(self) -> None:
        started, reached = self.nav.take_events()
        if not (started or reached) and not (self.nav.finished
                                             and self.mission_state == MISSION_STATE_ACTIVE):
            return
        if self.commander.mode == px4.MISSION_MODE:
            for seq in reached:
                self.publish(encode_mission_item_reached(seq))
            if started:
                self.mission.current = started[-1]
            if self.nav.finished and self.mission_state == MISSION_STATE_ACTIVE:
                self.mission_state = MISSION_STATE_COMPLETE
                self.commander.events.append(Event(Severity.INFO, "Mission finished, loitering"))
            self.send_mission_current()

    def _mission_changed(self, mission_type: int) -> None:
        self.commander.mission_available = bool(self.mission.mission)
        if mission_type == 0:
            self.mission_state = (MISSION_STATE_NOT_STARTED if self.mission.mission
                                  else MISSION_STATE_NONE)
            if self.commander.mode == px4.MISSION_MODE:
                self._nav_mode = None  # fly the new mission from its current item
        if mission_type == -1 and self.commander.mode == px4.MISSION_MODE:
            self._nav_mode = None

    def mission_current(self) -> Message:
        """MISSION_CURRENT: the current item, the count, the mission state."""
        n = len(self.mission.mission)
        return encode_mission_current(self.mission.current if n else 0, n,
                                      self.mission_state)

    def send_mission_current(self) -> None:
        self.publish(self.mission_current())

    def mission_set_current(self, seq: int) -> None:
        self.mission.set_current(seq)
        self.send_mission_current()

    # ----------------------------------------------------------------- battery, sensors
    def battery_check(self) -> None:
        """BAT_LOW_THR / BAT_CRIT_THR / BAT_EMERGEN_THR: the charge state and the warnings."""
        frac = max(0.0, 1.0 - self.consumed_mah / self.cfg.battery.capacity_mah)
        g = self.params.get
        state = BATTERY_OK
        for thr, st in (("BAT_LOW_THR", BATTERY_LOW), ("BAT_CRIT_THR", BATTERY_CRITICAL),
                        ("BAT_EMERGEN_THR", BATTERY_EMERGENCY)):
            v = g(thr)
            if v is not None and frac <= float(v):
                state = st
        if state > self.battery_state:
            text = {BATTERY_LOW: "Low battery level! Return advised",
                    BATTERY_CRITICAL: "Critical battery level!",
                    BATTERY_EMERGENCY: "Emergency battery level!"}[state]
            self.commander.events.append(Event(Severity.CRITICAL if state > BATTERY_LOW
                                               else Severity.WARNING, text))
        self.battery_state = state

    def apply_extra_params(self) -> None:
        """What the personality's parameters do: MPC_THR_HOVER scales the position loop,
        CAL_*_ID 0 is an uncalibrated sensor (arming refused, SYS_STATUS unhealthy), a
        CAL_MAGn_ID of a magnetometer that is not there refuses arming too, the board
        rotation turns the estimate, the land detector's parameters, the offboard-loss action
        of 1.14+ is COM_OBL_RC_ACT."""
        g = self.params.get
        hover = g("MPC_THR_HOVER")
        yaw_w = g("MC_YAW_WEIGHT")
        self.flight.yaw_weight = None if yaw_w is None else float(yaw_w)
        self.flight.configure(self.cfg, None if hover is None or hover == self.hover_default
                              else float(hover))
        self._sensor_checks()
        self.board_q = _board_rotation(g)
        ld = self.commander.land_detector
        if ld is not None:
            ld.configure(LandDetectorParams(
                float(g("LNDMC_TRIG_TIME")), float(g("LNDMC_Z_VEL_MAX")),  # type: ignore[arg-type]
                float(g("LNDMC_XY_VEL_MAX")), float(g("LNDMC_ROT_MAX")),  # type: ignore[arg-type]
                float(g("MPC_THR_MIN")), float(g("MPC_MANTHR_MIN")),  # type: ignore[arg-type]
                float(hover if hover is not None else self.hover_default)))
        rc_act = g("COM_OBL_RC_ACT")
        self.commander.loss_action = None if rc_act is None else int(rc_act)

    def _sensor_checks(self) -> None:
        """CAL_*_ID: the arming refusal and the unhealthy bits of what is not calibrated."""
        g = self.params.get
        problems, unhealthy = [], 0
        for name, text, bit in (("CAL_ACC0_ID", "Accel Sensor 0 missing", 2),
                                ("CAL_GYRO0_ID", "Gyro Sensor 0 missing", 1),
                                ("CAL_MAG0_ID", "Compass Sensor 0 missing", 4)):
            if g(name) == 0:
                problems.append(text)
                unhealthy |= bit
        for i in (1, 2, 3):
            if g(f"CAL_MAG{i}_ID") not in (None, 0):
                problems.append(f"Compass Sensor {i} missing")
                unhealthy |= 4
        self.commander.sensor_problem = problems[0] if problems else ""
        self.sensors_unhealthy = unhealthy

    def board(self, s: VehicleState) -> VehicleState:
        """The estimate as a board turned by ``q_b`` makes it: attitude q ⊗ q_b*, body rates
        R_b ω (positions and world velocities are not the IMU's)."""
        qb = self.board_q
        if qb is None:
            return s
        q = frames.quat_mul(frames.quat_from_euler(s.euler_rad), frames.quat_conj(qb))
        return VehicleState(s.t_s, s.pos_enu_m, s.vel_enu_m_s, frames.euler_from_quat(q),
                            frames.quat_rotate(qb, s.rates_flu_rad_s))

    def tilt(self) -> float:
        """Angle between body z and world z (rad)."""
        x = self.plant.x
        return math.acos(max(-1.0, min(1.0, math.cos(x[9]) * math.cos(x[10]))))

    # ------------------------------------------------------------- PX4 1.14+: EKF, land
    @property
    def lpos_z_offset(self) -> float:
        """PX4 1.14+ SIH: the local z (NED) of the true ground, the EKF's origin being off it:
        ``SIM_LPOS_Z0`` plus ``SIM_LPOS_ZDRIFT`` per second disarmed on the ground (at most
        1 m either way); 0 on <= 1.13."""
        if not self.personality.health_checks:
            return 0.0
        g = self.params.get
        drift = float(g("SIM_LPOS_ZDRIFT") or 0.0) * self._drift_s  # type: ignore[arg-type]
        return float(g("SIM_LPOS_Z0") or 0.0) + max(-1.0, min(1.0, drift))  # type: ignore

    @property
    def ekf_origin_alt_m(self) -> float:
        """PX4 1.14+ SIH: the EKF's origin altitude (``ref_alt``) is ``SIM_LPOS_Z0`` above the
        ground too (fixed at its first z reset: the 1.15 ULogs have ref_alt 1.48 / 1.88 m
        above SIH's ground), so the AMSL estimate, origin minus local z, is off only by the
        drift (ULog: -0.66 .. -0.37 m before arming); 0 on <= 1.13."""
        if not self.personality.health_checks:
            return 0.0
        return float(self.params.get("SIM_LPOS_Z0") or 0.0)  # type: ignore[arg-type]

    def _ekf_origin(self, dt: float) -> None:
        if not self.commander.armed and self.plant.on_ground:
            self._drift_s += dt
        self.home_on_arming()

    def here(self) -> HomePosition:
        """The estimate's position as HOME_POSITION gives it (lat, lon, alt AMSL, local NED)."""
        s = self.cond.estimate(self.clock.t_s, self.plant.x)
        n, e, d = frames.enu_to_ned(s.pos_enu_m)
        d += self.lpos_z_offset
        h = self.home
        lat, lon, alt = frames.ned_to_geodetic((n, e, d), h.lat_deg, h.lon_deg,
                                               h.alt_m + self.ekf_origin_alt_m)
        return lat, lon, alt, n, e, d

    def home_on_arming(self) -> bool:
        """PX4 1.14+ ``Commander::arm``: home is set where the vehicle arms (COM_HOME_EN);
        whether it was just set."""
        armed = self.commander.armed
        moved = armed and not self._armed_before and self.personality.health_checks
        if moved:
            self.home_position = self.here()
        self._armed_before = armed
        return moved

    def _detect_land(self, t: float, main: MainMode) -> None:
        """Feed the land detector (PX4 1.14+) what PX4's reads: the collective thrust
        setpoint, the estimate's speeds and roll-pitch rate, the accelerometer, whether the
        climb rate is controlled (Position, Auto, Offboard position / velocity) and the
        trajectory's vertical speed."""
        c = self.commander
        s = self.cond.estimate(t, self.plant.x)
        vx, vy, vz = s.vel_enu_m_s
        p, q, _ = s.rates_flu_rad_s
        fx, fy, fz = self.plant.specific_force_flu
        climb = main in (MainMode.POSCTL, MainMode.AUTO) or (
            main == MainMode.OFFBOARD and isinstance(self.setpoint, PositionSetpoint))
        pt = self.flight.pos_target
        vz_sp = -pt.vel_enu_m_s[2] if pt is not None and climb else math.nan
        assert c.land_detector is not None
        c.land_detector.update(t, LandInputs(
            c.armed, self.command.thrust_n / self.flight.fs.thrust_n, -vz, math.hypot(vx, vy),
            math.hypot(p, q), math.sqrt(fx * fx + fy * fy + fz * fz), climb, vz_sp))


def _board_rotation(g: Callable[[str], float | int | None]) -> frames.Quat | None:
    """SENS_BOARD_ROT and SENS_BOARD_X/Y/Z_OFF: PX4 turns the IMU data by the board rotation;
    on this perfectly aligned simulated board that makes the estimate turned by it (None: not
    turned)."""
    rot = px4.BOARD_ROTATIONS[int(g("SENS_BOARD_ROT") or 0)]
    offs = tuple(float(g(f"SENS_BOARD_{a}_OFF") or 0.0) for a in "XYZ")
    if not (any(rot) or any(offs)):
        return None

    def q_frd(r: float, p: float, y: float) -> frames.Quat:  # FRD Euler -> FLU q
        return frames.quat_from_euler((math.radians(r), -math.radians(p), -math.radians(y)))

    return frames.quat_mul(q_frd(*offs), q_frd(*rot))
