"""What the vehicle does in each mode: mode + setpoint + state -> (T, tau) for the mixer.

* disarmed: motors stopped; armed on the ground in Position / Hold / Land: idle (no thrust);
* Position (no RC, sticks centred) and Hold: hold the position and heading captured on entry;
* Takeoff: climb at ``MPC_TKO_SPEED`` to ``MIS_TAKEOFF_ALT`` (or NAV_TAKEOFF's altitude,
  :attr:`FlightControl.takeoff_alt_m`) above the ground, then Hold;
* Land: hold x-y, descend at ``MPC_LAND_SPEED``;
* Return, Mission, Hold after a reposition: the navigator's setpoint
  (:attr:`FlightControl.nav_out`, :mod:`smc_sitl.navigator`) through the position loop;
* Offboard: the last setpoint -- actuator controls straight to the mixer through
  :mod:`smc_offboard.autopilots.normalisation`, attitude / rates through the attitude and rate
  loops (a yaw rate given with an attitude is a feed-forward about the vertical; thrust
  ignored = zero thrust, as PX4), position / velocity through the position loop (a yaw rate
  with no yaw turns the heading setpoint). Collective thrust 0..1 of SET_ATTITUDE_TARGET uses
  the same full scale as group 0's throttle, ``4 b Omega_max^2``.

The position loop's thrust scale is ``MPC_THR_HOVER`` (PX4 mc_pos_control: collective =
``(a_z + g) * MPC_THR_HOVER / g``): at its default, the vehicle's real hover throttle, this is
the model's weight; another value makes the vehicle climb or sink until the velocity integral
takes it up, as a wrong MPC_THR_HOVER does in PX4.

The loops are :mod:`smc_offboard.control.px4_cascade`'s, the very classes of the in-process
controller ``px4_cascade`` (an OFFBOARD position setpoint gives the same command as
:class:`~smc_offboard.control.px4_cascade.PX4Cascade` fed the same reference).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from smc_offboard.autopilots.normalisation import FullScale, denormalise
from smc_offboard.autopilots.px4_cascade import AttitudeControl, PositionControl, RateControl
from smc_offboard.core.frames import Quat, quat_conj, quat_from_euler, quat_rotate
from smc_offboard.core.params import VehicleParams
from smc_offboard.core.types import Command, Vec3, VehicleState
from smc_sitl.autopilot import AutoSub, MainMode
from smc_sitl.config import SitlConfig
from smc_sitl.navigator import NavOutput
from smc_sitl.setpoints import ActuatorSetpoint, AttitudeSetpoint, PositionSetpoint, Setpoint

NAN = math.nan
_IDLE = Command(0.0, (0.0, 0.0, 0.0))


@dataclass(frozen=True, slots=True)
class AttitudeTarget:
    """What the inner loop aims at (for ATTITUDE_TARGET): ENU/FLU, thrust 0..1."""

    q_enu_flu: Quat
    rates_flu_rad_s: Vec3
    thrust: float


@dataclass(frozen=True, slots=True)
class PositionTarget:
    """What the position loop aims at (for POSITION_TARGET_LOCAL_NED), ENU, NaN = free."""

    pos_enu_m: Vec3
    vel_enu_m_s: Vec3
    acc_enu_m_s2: Vec3
    yaw_enu_rad: float
    yaw_rate_enu_rad_s: float


_AUTO_NAV = (AutoSub.LOITER, AutoSub.RTL, AutoSub.MISSION)


class FlightControl:
    """Mode logic over the inner loops; :meth:`update` once per inner-loop period."""

    def __init__(self, cfg: SitlConfig, vehicle: VehicleParams) -> None:
        self.vehicle = vehicle
        self.fs = FullScale.of(vehicle)
        #: PX4 1.14+ personality: MC_YAW_WEIGHT (the yaw-rate feed-forward then goes in before
        #: the rate limits and an ignored body rate holds the measured one, as PX4's
        #: AttitudeControl / mc_rate_control); None: the 1.13 loops as they were.
        self.yaw_weight: float | None = None
        self.configure(cfg)
        self._prev: tuple[MainMode, AutoSub, bool] | None = None
        self._hold_pos: Vec3 = (0.0, 0.0, 0.0)
        self._hold_yaw = 0.0
        self._thrust = 0.0
        self.target = AttitudeTarget((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)
        self.pos_target: PositionTarget | None = None
        self.takeoff_done = False
        #: The navigator's setpoint in Return / Mission / Hold-with-legs (set each period).
        self.nav_out: NavOutput | None = None
        #: NAV_TAKEOFF's altitude above home; None: MIS_TAKEOFF_ALT.
        self.takeoff_alt_m: float | None = None

    def configure(self, cfg: SitlConfig, hover_throttle: float | None = None) -> None:
        """(Re)build the loops from ``cfg`` (after a PARAM_SET); ``hover_throttle``
        (MPC_THR_HOVER) scales the position loop's thrust, None: the model's weight."""
        self.cfg = cfg
        self.att = AttitudeControl(cfg.attitude, 1.0 if self.yaw_weight is None
                                   else self.yaw_weight)
        self.rate = RateControl(cfg.attitude, self.vehicle)
        v = self.vehicle
        if hover_throttle is not None:
            v = dataclasses.replace(v, mass_kg=hover_throttle * v.max_thrust_n / v.gravity_m_s2)
        self.pos = PositionControl(cfg.position, v)

    def _reset(self) -> None:
        self.rate.reset()
        self.pos.reset()

    def update(self, mode: tuple[MainMode, AutoSub], armed: bool, s: VehicleState,
               sp: Setpoint | None, dt: float, landed: bool) -> Command:
        key = (mode[0], mode[1], armed)
        if key != self._prev:
            self._hold_pos, self._hold_yaw = s.pos_enu_m, s.euler_rad[2]
            self._prev = key
            self.takeoff_done = False
            self._reset()
        q = quat_from_euler(s.euler_rad)
        if not armed:
            self.target = AttitudeTarget(q, (0.0, 0.0, 0.0), 0.0)
            return _IDLE
        main, sub = mode
        if main == MainMode.AUTO and sub in _AUTO_NAV and self.nav_out is not None:
            n = self.nav_out
            if landed and not n.on_ground_ok:
                self._reset()
                self.target = AttitudeTarget(q, (0.0, 0.0, 0.0), 0.0)
                return _IDLE
            return self._position(s, q, n.pos_enu_m, n.vel_enu_m_s, (NAN, NAN, NAN),
                                  n.yaw_enu_rad, dt, landed)
        if main == MainMode.OFFBOARD:
            if isinstance(sp, ActuatorSetpoint):
                return denormalise(sp.controls, self.fs)
            if isinstance(sp, AttitudeSetpoint):
                return self._attitude(s, q, sp, dt, landed)
            if isinstance(sp, PositionSetpoint):
                yaw = sp.yaw_enu_rad
                if not math.isfinite(yaw) and math.isfinite(sp.yaw_rate_enu_rad_s):
                    self._hold_yaw += sp.yaw_rate_enu_rad_s * dt  # the heading setpoint turns
                return self._position(s, q, sp.pos_enu_m, sp.vel_enu_m_s, sp.acc_enu_m_s2,
                                      yaw, dt, landed, sp.yaw_rate_enu_rad_s)
            return self._hold(s, q, dt, landed)
        if landed and sub != AutoSub.TAKEOFF:
            self._reset()
            self.target = AttitudeTarget(q, (0.0, 0.0, 0.0), 0.0)
            return _IDLE
        if sub == AutoSub.TAKEOFF:
            alt = self.cfg.commander.takeoff_alt_m if self.takeoff_alt_m is None else (
                self.takeoff_alt_m)
            vz = min(self.cfg.commander.takeoff_speed_m_s,
                     self.cfg.position.z_p * (alt - s.pos_enu_m[2]))
            self.takeoff_done = s.pos_enu_m[2] >= alt - 0.05
            hx, hy, _ = self._hold_pos
            return self._position(s, q, (hx, hy, NAN), (NAN, NAN, vz), (NAN, NAN, NAN),
                                  self._hold_yaw, dt, landed)
        if sub == AutoSub.LAND:
            hx, hy, _ = self._hold_pos
            return self._position(s, q, (hx, hy, NAN),
                                  (NAN, NAN, -self.cfg.commander.land_speed_m_s),
                                  (NAN, NAN, NAN), self._hold_yaw, dt, landed)
        return self._hold(s, q, dt, landed)

    def direct(self, sp: ActuatorSetpoint) -> Command:
        """The actuator path alone, between inner-loop periods (OFFBOARD, armed)."""
        return denormalise(sp.controls, self.fs)

    def _hold(self, s: VehicleState, q: Quat, dt: float, landed: bool) -> Command:
        return self._position(s, q, self._hold_pos, (NAN, NAN, NAN), (NAN, NAN, NAN),
                              self._hold_yaw, dt, landed)

    def _position(self, s: VehicleState, q: Quat, pos: Vec3, vel: Vec3, acc: Vec3, yaw: float,
                  dt: float, landed: bool, yaw_rate: float = NAN) -> Command:
        if math.isfinite(yaw):
            self._hold_yaw = yaw  # a later setpoint without yaw keeps this heading
        else:
            yaw = self._hold_yaw
        self.pos_target = PositionTarget(pos, vel, acc, yaw, yaw_rate)
        out = self.pos.update(s.pos_enu_m, s.vel_enu_m_s, q, pos, vel, acc, yaw, dt, landed)
        rates_sp = self._att(q, out.q_sp, yaw_rate)
        self.target = AttitudeTarget(out.q_sp, rates_sp, out.thrust_n / self.fs.thrust_n)
        return Command(out.thrust_n, self.rate.update(s.rates_flu_rad_s, rates_sp, dt, landed))

    def _attitude(self, s: VehicleState, q: Quat, sp: AttitudeSetpoint, dt: float,
                  landed: bool) -> Command:
        self._thrust = sp.thrust if math.isfinite(sp.thrust) else 0.0  # PX4: ignored = 0
        self.pos_target = None
        if sp.q_enu_flu is not None:
            q_sp = sp.q_enu_flu
            rates_sp = self._att(q, q_sp, sp.rates_flu_rad_s[2])  # yaw-rate feed-forward (PX4)
        else:
            q_sp = q
            hold = s.rates_flu_rad_s if self.yaw_weight is not None else (0.0, 0.0, 0.0)
            rates_sp = tuple(r if math.isfinite(r) else h  # type: ignore[assignment]
                             for r, h in zip(sp.rates_flu_rad_s, hold, strict=True))
        self.target = AttitudeTarget(q_sp, rates_sp, self._thrust)
        return Command(self._thrust * self.fs.thrust_n,
                       self.rate.update(s.rates_flu_rad_s, rates_sp, dt, landed))


    def _att(self, q: Quat, q_sp: Quat, yaw_rate: float) -> Vec3:
        """Attitude P with the yaw-rate feed-forward: PX4 1.14+ adds it before the rate limits
        (``AttitudeControl::update``); the 1.13 personality after them, as it always has."""
        if self.yaw_weight is not None:
            return self.att.update(q, q_sp, yaw_rate)
        rates_sp = self.att.update(q, q_sp)
        if math.isfinite(yaw_rate):
            rates_sp = _add_vertical_rate(q, rates_sp, yaw_rate)
        return rates_sp


def _add_vertical_rate(q: Quat, rates_flu: Vec3, rate_z: float) -> Vec3:
    """``rates_flu`` plus a turn of ``rate_z`` about the world vertical, in body axes (PX4's
    yaw-rate feed-forward: ``rates_sp += q^-1 * e_z * yawspeed``)."""
    ez = quat_rotate(quat_conj(q), (0.0, 0.0, rate_z))
    return (rates_flu[0] + ez[0], rates_flu[1] + ez[1], rates_flu[2] + ez[2])
