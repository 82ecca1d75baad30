"""ArduCopter's flight modes over the shared loops, every attitude output through
``ArduCopterATC`` (``mode_guided.cpp``: ``set_angle``, ``angle_control_run``: GUID_TIMEOUT ->
level and hold, a positive climb rate or thrust takes off, GUID_OPTIONS bit 3 thrust as thrust,
climb rate limited to WPNAV_SPEED_UP / DN).

The simulated RC is ArduPilot SITL's (``SITL_State::init``: channels 1, 2, 4 at 1500, throttle
at 1000): sticks centred, throttle at its minimum. So STABILIZE gives no thrust, ALT_HOLD and
LOITER descend at PILOT_SPEED_DN and land (as in ArduPilot SITL without ``rc 3 1500``).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

from smc_offboard.autopilots.ardupilot_atc import ArduCopterATC
from smc_offboard.autopilots.ardupilot_motors import SPIN_ARM
from smc_offboard.autopilots.ardupilot_target import ARMING_DELAY_S
from smc_offboard.autopilots.px4_cascade import PositionControl
from smc_offboard.core.frames import Quat, quat_from_euler
from smc_offboard.core.params import ArduCopterATCGains, VehicleParams, load
from smc_offboard.core.types import Command, Vec3, VehicleState
from smc_sitl.autopilot import Commander, MainMode
from smc_sitl.clock import SimClock
from smc_sitl.config import SitlConfig
from smc_sitl.flight import AttitudeTarget, FlightControl, PositionTarget
from smc_sitl.personalities.ardupilot.params import ArduParamTable
from smc_sitl.personalities.ardupilot.personality import (
    BRAKE,
    GUID_THRUST_AS_THRUST,
    GUIDED,
    GUIDED_NOGPS,
    GUIDED_TAKEOFF,
    LAND,
    NAN,
    RTL,
    Mode,
)
from smc_sitl.setpoints import AttitudeSetpoint, PositionSetpoint, Setpoint


class ArduCopterFlight(FlightControl):
    """The flight modes' ArduCopter rules over the shared loops; the attitude output of every
    mode goes through ``ArduCopterATC`` (:mod:`smc_offboard.autopilots.ardupilot_atc`).

    * Armed on the ground: ARMING_DELAY_SEC (:data:`ARMING_DELAY_S`) at ground idle, then
      MOT_SPOOL_TIME of spool-up with zero throttle and the attitude controller relaxed
      (``zero_throttle_and_relax_ac`` until THROTTLE_UNLIMITED): no thrust, whatever the
      mode, for 2.5 s by default (the shared DataFlash log: take-off 2.5 s after arming).

    * GUIDED / GUIDED_NoGPS on SET_ATTITUDE_TARGET (``angle_control_run``): the thrust is a
      climb-rate stick (0.5 hold, 1 WPNAV_SPEED_UP, 0 WPNAV_SPEED_DN; the vertical loop
      integrates it into an altitude target) or, with GUID_OPTIONS bit 3, the throttle
      (-1..1, below 0 is 0); no target for GUID_TIMEOUT: level at the last heading, hold the
      altitude; landed, only a positive climb rate or thrust takes off.
    * GUIDED on a position / velocity target: the position loop (a velocity target times out
      to zero velocity); landed, nothing moves (NAV_TAKEOFF first, as ArduCopter).
    * STABILIZE: level, throttle stick at its minimum (no thrust); ALT_HOLD / LOITER: level
      (LOITER holds x-y), descend at PILOT_SPEED_DN; LAND: LAND_SPEED below LAND_ALT_LOW,
      LAND_SPEED_HIGH (or WPNAV_SPEED_DN) above; BRAKE: hold the position and altitude
      where it was entered.
    """

    def __init__(self, cfg: SitlConfig, vehicle: VehicleParams, params: ArduParamTable,
                 clock: SimClock, commander: Commander, atc: ArduCopterATC | None = None
                 ) -> None:
        self.params, self.clock, self.commander = params, clock, commander
        self.atc = atc
        super().__init__(cfg, vehicle)
        self.sp_t = -math.inf
        self._z_t = 0.0
        self._timed_out_at: Vec3 | None = None
        self._shut_down, self._idling = True, True

    def configure(self, cfg: SitlConfig, hover_throttle: float | None = None) -> None:
        """The shared loops, and a vertical loop limited to PILOT_SPEED_UP / DN for the pilot
        modes (ALT_HOLD, LOITER: ``get_pilot_speed_dn``)."""
        super().configure(cfg, hover_throttle)
        ap = self.params.ap
        up = ap.pilot.speed_up_cm_s / 100.0
        dn = (ap.pilot.speed_dn_cm_s or ap.pilot.speed_up_cm_s) / 100.0
        self.pos_pilot = PositionControl(dataclasses.replace(
            cfg.position, z_vel_max_up_m_s=up, z_vel_max_dn_m_s=dn), self.vehicle)
        self._pos_auto = self.pos

    @property
    def hover(self) -> float:
        """MOT_THST_HOVER (the attitude controller's), else the model's own hover throttle."""
        h = self.params.get("MOT_THST_HOVER")
        if h is not None:
            return float(h)
        v = self.vehicle
        return v.mass_kg * v.gravity_m_s2 / self.fs.thrust_n

    def _reset(self) -> None:
        super()._reset()
        self.pos_pilot.reset()
        if self.atc is not None:
            self.atc.reset()

    def update(self, mode: Mode, armed: bool, s: VehicleState, sp: Setpoint | None, dt: float,
               landed: bool) -> Command:
        since = self.clock.t_s - self.commander.armed_at_s
        self._shut_down, self._idling = not armed or since < ARMING_DELAY_S, False
        if armed and landed and since < ARMING_DELAY_S + self.params.ap.arming.spool_time_s:
            return self._idle(s, quat_from_euler(s.euler_rad))
        if not armed or mode in (GUIDED_TAKEOFF, RTL):
            return super().update(mode, armed, s, sp, dt, landed)
        key = (mode[0], mode[1], armed)
        if key != self._prev:
            self._hold_pos, self._hold_yaw = s.pos_enu_m, s.euler_rad[2]
            self._z_t = s.pos_enu_m[2]
            self._prev = key
            self.takeoff_done = False
            self._reset()
        return self._mode_command(mode, s, quat_from_euler(s.euler_rad), sp, dt, landed)

    def _mode_command(self, mode: Mode, s: VehicleState, q: Quat, sp: Setpoint | None,
                      dt: float, landed: bool) -> Command:
        ap = self.params.ap
        main = mode[0]
        level = quat_from_euler((0.0, 0.0, self._hold_yaw))
        pilot_dn = (ap.pilot.speed_dn_cm_s or ap.pilot.speed_up_cm_s) / 100.0
        if main == MainMode.MANUAL:
            return self._idle(s, q) if landed else self._angle(s, q, level, None, 0.0, dt)
        if landed and mode != GUIDED and mode != GUIDED_NOGPS:
            return self._idle(s, q)
        if main in (MainMode.ALTCTL, MainMode.POSCTL):
            self.pos = self.pos_pilot
            try:
                if main == MainMode.ALTCTL:
                    return self._climb(s, q, level, None, -pilot_dn, dt, landed)
                hx, hy, _ = self._hold_pos
                return self._position(s, q, (hx, hy, NAN), (NAN, NAN, -pilot_dn),
                                      (NAN, NAN, NAN), self._hold_yaw, dt, landed)
            finally:
                self.pos = self._pos_auto
        if mode == BRAKE:  # ModeBrake::run: zero velocity, the position where it stopped
            return self._position(s, q, self._hold_pos, (0.0, 0.0, 0.0), (NAN, NAN, NAN),
                                  self._hold_yaw, dt, landed)
        if mode == LAND:
            hx, hy, _ = self._hold_pos
            high = (ap.land.speed_high_cm_s or ap.wpnav.speed_dn_cm_s) / 100.0
            low_alt = ap.land.alt_low_cm / 100.0
            v = ap.land.speed_cm_s / 100.0 if s.pos_enu_m[2] < low_alt else high
            return self._position(s, q, (hx, hy, NAN), (NAN, NAN, -v), (NAN, NAN, NAN),
                                  self._hold_yaw, dt, landed)
        return self._guided(mode, s, q, sp, dt, landed)

    def _guided(self, mode: Mode, s: VehicleState, q: Quat, sp: Setpoint | None, dt: float,
                landed: bool) -> Command:
        ap = self.params.ap
        timed_out = self.clock.t_s - self.sp_t > ap.guided.timeout_s
        if isinstance(sp, AttitudeSetpoint):
            return self._guided_angle(s, q, sp, dt, landed, timed_out)
        if mode == GUIDED_NOGPS or landed:
            return self._idle(s, q)
        if isinstance(sp, PositionSetpoint):
            if all(v != v for v in sp.pos_enu_m) and timed_out:
                if self._timed_out_at is None:
                    self._timed_out_at = s.pos_enu_m
                x, y, z = self._timed_out_at
                return self._position(s, q, (x, y, z), (NAN, NAN, NAN), (NAN, NAN, NAN),
                                      self._hold_yaw, dt, landed)
            self._timed_out_at = None
            return super().update(GUIDED, True, s, sp, dt, landed)
        return self._hold(s, q, dt, landed)

    def _guided_angle(self, s: VehicleState, q: Quat, sp: AttitudeSetpoint, dt: float,
                      landed: bool, timed_out: bool) -> Command:
        ap = self.params.ap
        use_thrust = bool(ap.guided.options & GUID_THRUST_AS_THRUST)
        q_t, rates = sp.q_enu_flu, sp.rates_flu_rad_s
        raw = sp.thrust
        if timed_out:
            q_t, rates, use_thrust, raw = quat_from_euler((0.0, 0.0, self._hold_yaw)), (
                0.0, 0.0, 0.0), False, 0.5
        if q_t is not None:
            self._hold_yaw = _yaw(q_t)
        if use_thrust:
            thr = 0.0 if raw != raw else min(max(raw, -1.0), 1.0)
            positive = thr > 0.0
        else:
            climb = climb_rate(raw, ap.wpnav.speed_up_cm_s / 100.0,
                               ap.wpnav.speed_dn_cm_s / 100.0)
            positive = climb > 0.0
        if landed and not positive:
            self._z_t = s.pos_enu_m[2]
            return self._idle(s, q)
        if use_thrust:
            self._z_t = s.pos_enu_m[2]
            return self._angle(s, q, q_t, rates, max(thr, 0.0), dt)
        return self._climb(s, q, q_t, rates, climb, dt, landed)

    def _climb(self, s: VehicleState, q: Quat, q_t: Quat | None, rates: Vec3 | None,
               climb: float, dt: float, landed: bool) -> Command:
        """``set_pos_target_U_from_climb_rate`` + the vertical loop: the altitude target moves
        at ``climb``; throttle = MOT_THST_HOVER (g + a_z) / g (boosted for the tilt by the
        attitude controller)."""
        self._z_t += climb * dt
        z = s.pos_enu_m[2]
        self._z_t = min(max(self._z_t, z - 2.0), z + 2.0)  # the loop's leash
        out = self.pos.update(s.pos_enu_m, s.vel_enu_m_s, q, (NAN, NAN, self._z_t),
                              (NAN, NAN, climb), (NAN, NAN, NAN), self._hold_yaw, dt, landed)
        g = self.vehicle.gravity_m_s2
        throttle = max(self.hover * (out.acc_sp_enu_m_s2[2] + g) / g, 0.0)
        return self._angle(s, q, q_t, rates, throttle, dt)

    def _angle(self, s: VehicleState, q: Quat, q_t: Quat | None, rates: Vec3 | None,
               throttle: float, dt: float) -> Command:
        """The attitude controller on an attitude (+ body-rate feed-forward) or a body-rate
        target and ArduPilot's throttle_out."""
        self.pos_target = None
        if self.atc is not None:
            cmd: Command = self.atc.update(s, dt, attitude_flu=q_t, rates_flu=rates,
                                           throttle=throttle)
            self.target = AttitudeTarget(q_t or q, rates or (0.0, 0.0, 0.0), throttle)
            return cmd
        if q_t is not None:
            rates_sp = self.att.update(q, q_t)
            if rates is not None:
                rates_sp = (rates_sp[0] + rates[0], rates_sp[1] + rates[1],
                            rates_sp[2] + rates[2])
        else:
            rates_sp = rates or (0.0, 0.0, 0.0)
        cos_tilt = math.cos(s.euler_rad[0]) * math.cos(s.euler_rad[1])
        boost = 1.0 / min(max(cos_tilt, 0.5), 1.0)  # AC_AttitudeControl angle boost
        self.target = AttitudeTarget(q_t or q, rates_sp, throttle)
        return Command(min(throttle * boost, 1.0) * self.fs.thrust_n,
                       self.rate.update(s.rates_flu_rad_s, rates_sp, dt, False))

    def _position(self, s: VehicleState, q: Quat, pos: Vec3, vel: Vec3, acc: Vec3, yaw: float,
                  dt: float, landed: bool, yaw_rate: float = NAN) -> Command:
        """The position loop's thrust direction and heading as the attitude target, its
        vertical acceleration as throttle_out = MOT_THST_HOVER (g + a_z) / g (the position
        controller's ``set_throttle_out``, angle-boosted by the attitude controller)."""
        if self.atc is None:
            return super()._position(s, q, pos, vel, acc, yaw, dt, landed, yaw_rate)
        if math.isfinite(yaw):
            self._hold_yaw = yaw
        else:
            yaw = self._hold_yaw
        self.pos_target = PositionTarget(pos, vel, acc, yaw, yaw_rate)
        out = self.pos.update(s.pos_enu_m, s.vel_enu_m_s, q, pos, vel, acc, yaw, dt, landed)
        g = self.vehicle.gravity_m_s2
        throttle = max(self.hover * (out.acc_sp_enu_m_s2[2] + g) / g, 0.0)
        cmd: Command = self.atc.update(s, dt, attitude_flu=out.q_sp, rates_flu=None,
                                       throttle=throttle)
        self.target = AttitudeTarget(out.q_sp, (0.0, 0.0, 0.0), throttle)
        return cmd

    def motor_outputs(self) -> tuple[float, float, float, float]:
        """``AP_MotorsMulticopter``'s ``_actuator`` of motors 1..4 (ArduPilot's order), what
        ``output_to_pwm`` writes: 0 in SHUT_DOWN (disarmed, or within ARMING_DELAY_SEC:
        ``Copter::motors_output`` does ``output_min``), MOT_SPIN_ARM at GROUND_IDLE (landed; the
        spool ramps between the states are not modelled), else the attitude controller's."""
        if self._shut_down:
            return (0.0, 0.0, 0.0, 0.0)
        if self._idling:
            return (SPIN_ARM,) * 4
        return self.atc.actuator if self.atc is not None else (0.0, 0.0, 0.0, 0.0)

    def _idle(self, s: VehicleState, q: Quat) -> Command:
        """Landed / disarmed: ``make_safe_ground_handling`` (motors at idle, no thrust)."""
        self._idling = True
        self._reset()
        self.pos_target = None
        self.target = AttitudeTarget(q, (0.0, 0.0, 0.0), 0.0)
        return Command(0.0, (0.0, 0.0, 0.0))


def climb_rate(thrust: float, up_m_s: float, down_m_s: float) -> float:
    """SET_ATTITUDE_TARGET's thrust as ArduCopter's climb-rate stick (m/s, up): 0.5 holds,
    1 climbs at WPNAV_SPEED_UP, 0 descends at WPNAV_SPEED_DN, linear between; NaN is 0.5."""
    t = 0.5 if thrust != thrust else min(max(thrust, 0.0), 1.0)
    if t == 0.5:
        return 0.0
    return (t - 0.5) * 2.0 * up_m_s if t > 0.5 else (t - 0.5) * 2.0 * down_m_s


def _yaw(q: Quat) -> float:
    w, x, y, z = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def make_atc(params_dir: Path, vehicle: VehicleParams) -> tuple[ArduCopterATC,
                                                                  ArduCopterATCGains]:
    """``ArduCopterATC`` with ``params/gains/ardupilot_atc.yaml``."""
    gains = load(params_dir / "gains" / "ardupilot_atc.yaml", ArduCopterATCGains)
    return ArduCopterATC(gains, vehicle), gains
