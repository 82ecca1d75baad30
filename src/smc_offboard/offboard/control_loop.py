"""The offboard's control loop: telemetry -> law -> setpoint message, and the reference it
flies (the scenario's, a take-off path to its start, a hold).

Each step gets the state in the scenario's frame (its origin the take-off point), the Euler
rates differentiated or rebuilt, and the reference of the phase; the law's command becomes the
output's setpoint, on the rates and attitude outputs scaled to the autopilot's hover throttle
and kept within its limits (:mod:`~smc_offboard.offboard.calibration`); on ArduCopter the rates
cancel its angle loop on its own integrated target, predicted here
(:mod:`~smc_offboard.autopilots.ardupilot_target`). Non-finite telemetry never reaches the
law; a non-finite command aborts the flight.

With ``output = position`` no law runs here: each step sends the reference as
SET_POSITION_TARGET_LOCAL_NED and the autopilot's own cascade flies it (``px4_cascade`` over
MAVLink); the logged rows carry NaN where the offboard computes no command.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any, NamedTuple

from smc_offboard.autopilots.ardupilot_target import ArduCopterRateTarget, relaxed_s
from smc_offboard.autopilots.normalisation import FullScale
from smc_offboard.control import Controller, make_controller
from smc_offboard.control.excitation import IdentificationExcitation
from smc_offboard.control.sosmc_hw import HardwareSOSMC
from smc_offboard.core import frames
from smc_offboard.core.params import PositionLoopParams, VehicleParams
from smc_offboard.core.types import Command, ControlStatus, Reference, Vec3, VehicleState
from smc_offboard.offboard.calibration import Limits, RateLimiter, ThrustScale
from smc_offboard.offboard.config import FlightAborted, FlightConfig, NonFiniteCommand
from smc_offboard.offboard.outputs import (
    IGNORE_BODY_RATES,
    NEUTRAL_POSITION,
    ActuatorSetpoint,
    AttitudeSetpoint,
    PositionSetpoint,
    Setpoint,
    make_setpoint,
    position_setpoint,
)
from smc_offboard.offboard.session import Session
from smc_offboard.sim.estimation import EulerRateDifferentiator
from smc_offboard.sim.loop import initial_state
from smc_offboard.sim.trajectories import TrajectoryFn, make_trajectory, transition
from smc_offboard.wire import flight_modes as fm
from smc_offboard.wire import link

_NAN = math.nan
_isfinite = math.isfinite
#: The logged command and internals of a step in which the offboard computes none.
NO_COMMAND = Command(_NAN, (_NAN, _NAN, _NAN))
NO_STATUS = ControlStatus((_NAN,) * 4, (_NAN,) * 4, (_NAN,) * 4, (_NAN,) * 4, (_NAN,) * 4,
                          (_NAN, _NAN, _NAN), (_NAN, _NAN, _NAN))


def _minus(a: Vec3, b: Vec3) -> Vec3:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _shifted(r: Reference, by: Vec3) -> Reference:
    """``r`` moved by ``by`` (scenario frame -> the autopilot's local frame)."""
    p = r.pos_enu_m
    return r._replace(pos_enu_m=(p[0] + by[0], p[1] + by[1], p[2] + by[2]))


class Step(NamedTuple):
    """One control step: the state the law saw, the reference (at ``t_ref``), the command
    and internals, the setpoint."""

    s: VehicleState
    t_ref: float
    ref: Reference
    cmd: Command
    status: ControlStatus
    sp: Setpoint
    #: ``--shadow``: the law's would-be setpoint (``sp`` is what the autopilot was sent)
    shadow: Setpoint | None = None


class ControlLoop:
    """The law (None when the autopilot's cascade flies the reference), the reference and the
    setpoints of one flight; the calibration read from the autopilot is handed to it by
    :meth:`calibrate`."""

    def __init__(self, cfg: FlightConfig, session: Session, vehicle: VehicleParams,
                 gains: object, position_loop: PositionLoopParams) -> None:
        self.cfg = cfg
        self.session = session
        self.vehicle = vehicle
        self.fs = FullScale.of(vehicle)
        self._gains, self._position_loop = gains, position_loop
        #: SET_ATTITUDE_TARGET's scale and limits, from the autopilot's parameters (rates and
        #: attitude outputs); None until read
        self.limits = Limits()
        self.scale: ThrustScale | None = None
        #: the full scale with the thrust's from ``scale`` (once calibrated)
        self._scaled_fs = self.fs
        self.params_read: dict[str, float] = {}
        self.rate_limiter = RateLimiter(self.limits)
        #: ArduCopter's integrated attitude target under the rates output, predicted
        self.ap_target: ArduCopterRateTarget | None = None
        self.ctrl: Controller | None = None if (
            cfg.output == "position" and not cfg.shadow) else self._make_law(position_loop)
        self.differentiator = EulerRateDifferentiator()
        self.period = 1.0 / cfg.rate_hz
        self.traj = make_trajectory(cfg.scenario.trajectory)
        init = initial_state(cfg.scenario)
        self.initial_pos = (init[0], init[1], init[2])
        #: where the scenario's origin is in the autopilot's local frame (ENU): the take-off
        #: point, not the local origin (PX4 1.14+ SIH: 1-2 m off the ground)
        self.anchor: Vec3 = (0.0, 0.0, 0.0)
        self.truth_anchor: Vec3 = (0.0, 0.0, 0.0)
        self.anchored = False
        self.hold_ref: Reference | None = None
        self.takeoff_traj: TrajectoryFn | None = None
        self.takeoff_end = 0.0
        self.takeoff_path_s = 0.0
        self._takeoff_frozen_s = self._takeoff_stall_s = 0.0

    # ------------------------------------------------------------------ calibration
    def calibrate(self, limits: Limits, scale: ThrustScale, params_read: dict[str, float]) -> None:
        """The autopilot's limits and hover throttle for the setpoints; on ArduCopter's rates
        output, its attitude target predicted from its angle gains."""
        self.limits, self.scale, self.params_read = limits, scale, params_read
        self._scaled_fs = replace(self.fs, thrust_n=scale.full_scale_n)
        self.rate_limiter = RateLimiter(limits)
        ses, gain = self.session, limits.attitude_gain
        if (ses.output == "rates" and ses.autopilot == fm.MAV_AUTOPILOT_ARDUPILOTMEGA
                and all(math.isfinite(k) for k in gain)):
            self.ap_target = ArduCopterRateTarget(gain)

    def limit_tilt(self, tilt_rad: float) -> None:
        """The flat map's tilt clamp at the autopilot's (ANGLE_MAX, MPC_TILTMAX_AIR)."""
        if tilt_rad < self._position_loop.max_tilt_rad and self.ctrl is not None:
            loop = replace(self._position_loop, max_tilt_rad=tilt_rad)
            self.ctrl = self._make_law(loop)

    def _make_law(self, loop: PositionLoopParams) -> Controller:
        """The law; with ``--identify`` inside the identification excitation (its doublets in
        the unit of the output the session picks later, on the scenario's clock only)."""
        law = make_controller(self.cfg.controller, self._gains, self.vehicle,
                              loop)  # type: ignore[arg-type]
        if not self.cfg.identify:
            return law
        return IdentificationExcitation(law, self.vehicle, lambda: self.session.output,
                                        segment=1 if self.cfg.takeoff else 0)

    # ------------------------------------------------------------------ frame and phases
    def in_scenario_frame(self, s: VehicleState) -> VehicleState:
        """Telemetry relative to the take-off point (the scenario's origin)."""
        if not self.anchored:
            return s
        return s._replace(pos_enu_m=_minus(s.pos_enu_m, self.anchor))

    def anchor_at(self, s: VehicleState) -> VehicleState:
        """Take the vehicle's position on the ground, armed, as the scenario's origin (the
        take-off point; PX4's and ArduPilot's local origin is where the estimator started,
        in SIH 1-2 m off the ground); the take-off path starts from it."""
        ses = self.session
        if not ses.armed_at_start:
            self.anchor = s.pos_enu_m
        elif ses.home is not None:  # in the air already: home is where it took off
            self.anchor = frames.ned_to_enu(ses.home[1])
        # the truth relative to the same physical point: a constant offset between the
        # simulator's truth and the estimate's frame (home's altitude, the z origin) cancels
        truth = ses.truth.at(s.t_s, 1.5 * self.period)
        self.truth_anchor = (truth.pos_enu_m if truth is not None and not ses.armed_at_start
                             else self.anchor)
        self.anchored = True
        s = self.in_scenario_frame(s)
        if self.ctrl is not None:  # what it did on the ground, disarmed or spooling, is gone
            self.ctrl.reset()
        self.rate_limiter.reset()
        self.make_takeoff(s)
        return s

    def make_takeoff(self, s: VehicleState) -> None:
        """The take-off path: straight up by ``takeoff_climb_m`` (at most to the initial
        height), heading held, then to the scenario's initial position and yaw; each leg a
        rest-to-rest quintic at ``takeoff_speed_m_s`` / ``takeoff_yaw_rate_rad_s``."""
        cfg = self.cfg
        p0, yaw0 = s.pos_enu_m, s.euler_rad[2]
        yaw1 = cfg.scenario.trajectory.yaw_rad
        climb = min(cfg.takeoff_climb_m, max(self.initial_pos[2] - p0[2], 0.0))
        lift = (p0[0], p0[1], p0[2] + climb)
        t_lift = max(2.0, climb / cfg.takeoff_speed_m_s) if climb > 0.0 else 0.0
        turn = abs(math.remainder(yaw1 - yaw0, math.tau))
        t_move = max(3.0, math.dist(lift, self.initial_pos) / cfg.takeoff_speed_m_s,
                     turn / cfg.takeoff_yaw_rate_rad_s)
        up = transition(p0, yaw0, lift, yaw0, t_lift)
        move = transition(lift, yaw0, self.initial_pos, yaw1, t_move)
        self.takeoff_traj = lambda t: up(t) if t < t_lift else move(t - t_lift)
        duration = t_lift + t_move
        self.takeoff_path_s = duration
        self.takeoff_end = duration + self.cfg.settle_s
        self._takeoff_frozen_s = self._takeoff_stall_s = 0.0

    def takeoff_over(self, s: VehicleState, phase_t0: float) -> bool:
        """The take-off path flown and settled (its clock does not count while it waited)."""
        return s.t_s - phase_t0 - self._takeoff_frozen_s >= self.takeoff_end

    def start_scenario(self) -> None:
        """Spawned at the initial state (no take-off): start as smc-sim does."""
        if not self.cfg.takeoff and self.ctrl is not None:
            self.ctrl.reset()
            self.differentiator.reset()

    def hold_end(self) -> None:
        """After the scenario: hold its end point."""
        end = self.traj(self.cfg.scenario.duration_s)
        self.hold_ref = Reference(end.pos_enu_m, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), end.yaw_rad)

    # ------------------------------------------------------------------ one step
    def step(self, s: VehicleState, phase: str, phase_t0: float, dt: float,
             step_s: float) -> Step:
        """The reference, the law's command and the setpoint for the state ``s`` (scenario
        frame); ``step_s``: the time since the last step (the take-off clock's wait)."""
        if self.ctrl is None or self.cfg.shadow:  # the autopilot's cascade flies it
            t_ref, ref = self._reference(s, phase, phase_t0, step_s)
            sp: Setpoint = position_setpoint(_shifted(ref, self.anchor))
            return Step(s, t_ref, ref, NO_COMMAND, NO_STATUS, sp)
        if self.cfg.euler_rates == "differentiated":
            s = VehicleState(*s[:5], self.differentiator.update(s.t_s, s.euler_rad))
        t_ref, ref = self._reference(s, phase, phase_t0, step_s)
        cmd, status = self.ctrl.update(t_ref, s, ref, dt)
        tau = cmd.torque_flu_nm
        if not (_isfinite(cmd.thrust_n) and _isfinite(tau[0]) and _isfinite(tau[1])
                and _isfinite(tau[2])):
            raise NonFiniteCommand(s.t_s)
        sp = self._make_setpoint(s, cmd, status, dt, phase, phase_t0)
        return Step(s, t_ref, ref, cmd, status, sp)

    def _reference(self, s: VehicleState, phase: str, phase_t0: float,
                   step_s: float) -> tuple[float, Reference]:
        if phase == "scenario":
            t = s.t_s - phase_t0
            return t, self.traj(t)
        if phase == "takeoff" and self.takeoff_traj is not None:
            return self._takeoff_reference(s, phase_t0, step_s)
        if self.hold_ref is None:
            self.hold_ref = Reference(s.pos_enu_m, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                                      s.euler_rad[2])
        return 0.0, self.hold_ref

    def _takeoff_reference(self, s: VehicleState, phase_t0: float,
                           step_s: float) -> tuple[float, Reference]:
        """The take-off path's reference; its clock waits (the reference holds still) while
        the vehicle lags it by more than ``takeoff_lag_m`` / ``takeoff_lag_rad``, e.g. on the
        ground while the motors spool up, so that it never lifts off into a reference that
        ran away (ArduCopter took 2.6 s to leave the ground in the shared flight); a wait of
        ``takeoff_stall_s`` at a stretch ends the flight."""
        assert self.takeoff_traj is not None
        cfg = self.cfg
        t = s.t_s - phase_t0 - self._takeoff_frozen_s
        ref = self.takeoff_traj(t)
        if 0.0 < t < self.takeoff_path_s and self._lags(s, ref):
            self._takeoff_frozen_s += step_s
            self._takeoff_stall_s += step_s
            if self._takeoff_stall_s > cfg.takeoff_stall_s:
                raise FlightAborted(
                    f"the vehicle did not follow the take-off path: more than "
                    f"{cfg.takeoff_lag_m:g} m or {cfg.takeoff_lag_rad:g} rad behind "
                    f"it for {cfg.takeoff_stall_s:g} s (|e_pos| "
                    f"{math.dist(s.pos_enu_m, ref.pos_enu_m):.2f} m)")
            t = s.t_s - phase_t0 - self._takeoff_frozen_s
            r = self.takeoff_traj(t)
            ref = Reference(r.pos_enu_m, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), r.yaw_rad)
        else:
            self._takeoff_stall_s = 0.0
        return t, ref

    def _lags(self, s: VehicleState, ref: Reference) -> bool:
        return (math.dist(s.pos_enu_m, ref.pos_enu_m) > self.cfg.takeoff_lag_m
                or abs(math.remainder(ref.yaw_rad - s.euler_rad[2], math.tau))
                > self.cfg.takeoff_lag_rad)

    # ------------------------------------------------------------------ setpoints
    def would_be_setpoint(self, s: VehicleState, cmd: Command, status: ControlStatus,
                          dt: float, phase: str, phase_t0: float, output: str) -> Setpoint:
        """``--shadow``: the setpoint the law would send on ``output``, not sent."""
        return self._make_setpoint(s, cmd, status, dt, phase, phase_t0, output)

    def _make_setpoint(self, s: VehicleState, cmd: Command, status: ControlStatus,
                       dt: float, phase: str, phase_t0: float,
                       output: str | None = None) -> Setpoint:
        """The output's setpoint; SET_ATTITUDE_TARGET scaled to the autopilot's hover throttle,
        its tilt and body rates kept within the autopilot's limits; on ArduCopter the rates
        cancel its angle loop on its own integrated target (:mod:`.ardupilot_target`)."""
        output = output or self.session.output
        assert output is not None
        if self.scale is None:
            return make_setpoint(output, cmd, status, self.fs)
        sp = make_setpoint(output, cmd, status, self._scaled_fs, self.limits.tilt_max_rad,
                           self.limits.thrust_range, self._feedforward())
        if isinstance(sp, AttitudeSetpoint) and output == "rates":
            rates = sp.body_rates_frd_rad_s
            tgt = self.ap_target
            if tgt is not None and self._arducopter_relaxed(s, phase, phase_t0):
                tgt.relax()
            elif tgt is not None:
                rates = frames.flu_to_frd(tgt.rates(s.euler_rad, frames.frd_to_flu(rates), dt))
            rates = self.rate_limiter(rates, dt)
            if tgt is not None:
                tgt.sent(frames.frd_to_flu(rates))
            sp = AttitudeSetpoint(sp.type_mask, sp.q_ned_frd, rates, sp.thrust, sp.clipped)
        return sp

    def _arducopter_relaxed(self, s: VehicleState, phase: str, phase_t0: float) -> bool:
        """Whether ArduCopter holds its attitude target on the vehicle now: before the
        take-off, and through its arming delay and spool-up after arming on the ground
        (:func:`~smc_offboard.autopilots.ardupilot_target.relaxed_s` from the arming)."""
        if phase not in ("takeoff", "scenario"):
            return True
        return (phase == "takeoff" and not self.session.armed_at_start
                and s.t_s - phase_t0 < relaxed_s(self.params_read))

    def _feedforward(self) -> tuple[Vec3, Vec3, str] | None:
        """The ``attitude`` output's Euler-rate feed-forward, for a controller that gives one
        (``sosmc_hw``): through ArduCopter's body rates, or PX4's yaw rate and the lead of its
        attitude P (:func:`~smc_offboard.offboard.outputs.attitude_feedforward`)."""
        if self.session.output != "attitude":
            return None
        law = getattr(self.ctrl, "inner", self.ctrl)  # --identify: the law inside
        if not isinstance(law, HardwareSOSMC):
            return None
        style = ("body_rates" if self.session.autopilot == fm.MAV_AUTOPILOT_ARDUPILOTMEGA
                 else "lead")
        return law.euler_rate_ff, self.limits.attitude_gain, style

    def neutral_message(self) -> Any:
        """A neutral setpoint until the first control step: it also starts a lockstep SITL,
        which streams nothing before a setpoint arrives (ignored outside OFFBOARD)."""
        neutral: Setpoint
        if self.session.output == "actuator":
            neutral = ActuatorSetpoint((0.0, 0.0, 0.0, 0.0), False)
        elif self.session.output == "position":
            neutral = NEUTRAL_POSITION
        else:
            neutral = AttitudeSetpoint(IGNORE_BODY_RATES, (1.0, 0.0, 0.0, 0.0),
                                       (0.0, 0.0, 0.0), 0.0, False)
        return self.setpoint_message(neutral, 0.0)

    def setpoint_message(self, sp: Setpoint, t_s: float) -> Any:
        """``sp`` as the MAVLink message to the autopilot, stamped ``t_s``."""
        target = self.session.target
        assert target is not None
        if isinstance(sp, ActuatorSetpoint):
            return link.actuator_control_target(int(t_s * 1e6), target, sp.controls)
        if isinstance(sp, PositionSetpoint):
            return link.position_target_local_ned(int(t_s * 1e3), target, sp.type_mask,
                                                  sp.pos_ned_m, sp.vel_ned_m_s, sp.acc_ned_m_s2,
                                                  sp.yaw_ned_rad)
        return link.attitude_target(int(t_s * 1e3), target, sp.type_mask, sp.q_ned_frd,
                                    sp.body_rates_frd_rad_s, sp.thrust)


__all__ = ["NO_COMMAND", "NO_STATUS", "ControlLoop", "Step"]
