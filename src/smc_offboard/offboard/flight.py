"""The offboard flight: stream, arm, OFFBOARD (PX4) or GUIDED (ArduPilot), take off, fly the
scenario, land. The I/O edge: it owns the link, the log and the clock; the control law inside is
the same object ``smc-sim`` runs.

:class:`OffboardFlight` runs the phases and composes the parts: the MAVLink session
(:mod:`~smc_offboard.offboard.session`), the autopilot's parameters
(:mod:`~smc_offboard.offboard.parameter_setup`), the commands per autopilot
(:mod:`~smc_offboard.offboard.actions`), the control loop
(:mod:`~smc_offboard.offboard.control_loop`) and the flight record
(:mod:`~smc_offboard.offboard.flight_record`).

Control steps are driven by telemetry: one step per new (attitude, local position) pair, so that
in lockstep each step sees one instant of the simulated vehicle; in real time a new attitude
alone also triggers a step once 1.5 control periods have passed (a slower position stream). dt
is measured from the autopilot's timestamps and clamped to [0.5, 2] nominal periods.

Real autopilots (issues 10, 14): the flight waits for the position estimate
(``ekf_timeout_s``); PX4 1.14+ and ArduPilot switch to OFFBOARD / GUIDED before arming; the
scenario's origin is the take-off point; the take-off reference waits for a vehicle that lags it.

Issue 24: each control step of the take-off and the scenario is checked against the envelope
(:mod:`~smc_offboard.offboard.envelope`); a breach asks for the autopilot's position hold at
that step (phase ``holding``: none of the law's setpoints after it, in lockstep only neutral
ticks for the simulator's clock) and the flight ends, exit 1, once a HEARTBEAT says the hold.
``--shadow`` (:mod:`~smc_offboard.offboard.shadow`): the autopilot's cascade flies the reference,
the law runs beside it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

from smc_offboard.core import frames
from smc_offboard.core.params import PositionLoopParams, VehicleParams
from smc_offboard.core.types import Reference, Vec3, VehicleState
from smc_offboard.offboard.actions import AutopilotActions
from smc_offboard.offboard.ardupilot_actions import NavTakeoff, lockstep_tick
from smc_offboard.offboard.collector import StepCollector
from smc_offboard.offboard.config import FlightAborted, FlightConfig, NonFiniteCommand
from smc_offboard.offboard.control_loop import NO_COMMAND, NO_STATUS, ControlLoop, Step
from smc_offboard.offboard.envelope import CHECKED_PHASES, Breach, Envelope, pinned_side
from smc_offboard.offboard.flight_record import FlightRecord, FlightResult, link_stats, status_text
from smc_offboard.offboard.outputs import NEUTRAL_POSITION
from smc_offboard.offboard.parameter_setup import ParameterSetup
from smc_offboard.offboard.port import MavlinkPort
from smc_offboard.offboard.preflight import PreflightChecks
from smc_offboard.offboard.session import Session
from smc_offboard.offboard.shadow import Shadow
from smc_offboard.wire.log_schema import ABORT_PREFIX, END_TEXT, START_PREFIX

#: Phases flown in OFFBOARD / GUIDED only: out of it there, the flight has been taken over.
TAKEN_OVER_PHASES = ("nav_takeoff", "takeoff", "scenario")

#: The last setpoint goes again when nothing has answered it for this long ...
RESEND_S = 0.1
#: ... and in lockstep before the simulator's first telemetry, this long (:func:`resend_s`).
LOCKSTEP_FIRST_ANSWER_S = 2.0


def _measured_dt(dt: float, period: float) -> float:
    """The step's dt: the nominal period when the timestamps agree with it to within 5 %
    (millisecond timestamps carry rounding), else the measured one clamped to [0.5, 2] periods."""
    if abs(dt - period) <= 0.05 * period:
        return period
    return min(max(dt, 0.5 * period), 2.0 * period)


def resend_s(lockstep: bool, answered: bool) -> float:
    """How long the last setpoint waits for an answer before it goes again: :data:`RESEND_S`
    (PX4's OFFBOARD wants 2 Hz at least; in lockstep a step whose telemetry the link's loss
    model dropped has no answer). In lockstep before the simulator's first answer,
    :data:`LOCKSTEP_FIRST_ANSWER_S`: the first step of a loaded machine can take over 0.1 s,
    and a second setpoint then would step the clock once more than the flight asked for."""
    return LOCKSTEP_FIRST_ANSWER_S if lockstep and not answered else RESEND_S


class OffboardFlight:
    """One flight of ``cfg.scenario`` with ``cfg.controller`` over ``port``."""

    #: ArduCopter's NAV_TAKEOFF climb (position output from the ground), once asked for
    nav_takeoff: NavTakeoff | None = None

    def __init__(self, cfg: FlightConfig, port: MavlinkPort, vehicle: VehicleParams,
                 gains: object, position_loop: PositionLoopParams,
                 status_line: Callable[[str, bool], None] | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 notify: Callable[[str], None] | None = None) -> None:
        """``status_line(text, keep)``: the live status, ``keep`` when the phase changed (the
        line of the phase that ended stays); ``notify``: one-off lines (the output chosen)."""
        self.cfg = cfg
        self.port = port
        self.clock = clock
        self.period = 1.0 / cfg.rate_hz
        self.record = FlightRecord(port, self.period, status_line, notify)
        self.session = Session(cfg, port, clock, self.record)
        self.tracker = self.session.tracker
        self.control = ControlLoop(cfg, self.session, vehicle, gains, position_loop)
        self.actions = AutopilotActions(cfg, self.session)
        self.parameters = ParameterSetup(cfg, self.session, self.control, vehicle)
        self.checks = PreflightChecks(cfg, self.session, vehicle)
        self.phase = "connect"
        self.phase_t0 = 0.0
        self.started: float | None = None
        self.first_step_t: float | None = None
        self.last_step_t: float | None = None
        self.last_step_wall = -math.inf
        self.last_setpoint: Any = None
        self.scenario_done = False
        #: The autopilot left OFFBOARD / GUIDED under us: nothing more is asked of it.
        self.taken_over = False
        self._step_s = 0.0
        self.envelope = None if cfg.envelope is None else Envelope(cfg.envelope)
        #: the limit breached (the vehicle handed to the autopilot's hold), and when it held
        self.breach: Breach | None = None
        self._hold_asked_t = 0.0
        self.held = False
        self.shadow = Shadow(cfg, self.session, self.control, vehicle) if cfg.shadow else None
        self._collector: StepCollector | None = None

    # ------------------------------------------------------------------ top level
    def run(self) -> FlightResult:
        self.started = self.clock()
        self.session.wait_heartbeat()
        self.session.choose_output()
        self.checks.read_parameters()
        self.parameters.calibrate()
        self.checks.check_parameters()
        self.session.request_streams()
        if self.shadow is not None:
            self.shadow.start()
        self.last_setpoint = self.control.neutral_message()
        self.phase = "prestream"
        with StepCollector() as self._collector:
            while self.phase != "done":
                self._spin()
        return self.result()

    def scored_steps(self) -> int:
        """Control steps recorded in the scored phase so far."""
        return self.record.scored_steps()

    def result(self) -> FlightResult:
        """The scored phase so far (all of it after :meth:`run`; after an interruption, what
        was flown, ``scenario_completed`` saying whether it reached its end). Scored on the
        truth when it came for (nearly) every scored step, else on the telemetry."""
        wall_s = 0.0 if self.started is None else self.clock() - self.started
        ses, ctl = self.session, self.control
        res = self.record.result(self.scenario_done, wall_s, link_stats(self.tracker.stats))
        version = None if ses.autopilot_version is None else str(ses.autopilot_version)
        return replace(res, output=ses.output or "", output_reason=ses.output_reason,
                       autopilot_version=version, calibration=self.parameters.calibration(),
                       anchor_enu_m=ctl.anchor if ctl.anchored else None,
                       envelope_breach=None if self.breach is None else self.breach.as_json(),
                       shadow=None if self.shadow is None else self.shadow.result(
                           self.cfg.envelope))

    def restore_parameters(self) -> str | None:
        """Put back a parameter this flight set (also after an abort); what was done, or
        None when there was nothing to restore."""
        return self.parameters.restore_parameters()

    def abort_to_safe_mode(self, reason: str = "") -> str:
        """Best effort after a fault: stop commanding, ask for land (or hold with --no-land),
        nothing once the autopilot left the companion mode under us (the pilot has it); a
        scored phase cut short gets ``SMC aborted: reason`` in the log (and no "SMC end").

        Returns what was done, for the one-line exit message."""
        if self.breach is not None:
            return self._after_breach()
        if self.phase == "scenario" and not self.scenario_done:
            self.record.log_text(f"{ABORT_PREFIX} {reason or 'stopped'} at t="
                                 f"{self._scenario_time():.3f} s")
        if self.taken_over:
            return "stopped commanding; nothing asked of the autopilot"
        if self.session.target is None or self.phase in ("connect", "prestream", "arm"):
            return "nothing was flying"
        which = "land" if self.cfg.land else "hold"
        try:
            self.actions.set_mode(which, wait=False)
        except OSError as exc:
            return f"could not ask the autopilot to {which}: {exc}"
        return f"asked the autopilot to {which}"

    def _after_breach(self) -> str:
        """What an envelope breach left the autopilot doing (the exit line's end)."""
        mode = self.actions.mode_name()
        if self.held:
            return f"the autopilot holds ({mode}, confirmed by its HEARTBEAT); nothing more asked"
        try:
            self.actions.set_mode("hold", wait=False)
        except OSError as exc:
            return f"could not ask the autopilot to hold: {exc}"
        return f"asked the autopilot to hold again (its HEARTBEAT still says {mode})"

    def status_text(self) -> str:
        """``t_flight``: autopilot time since the first control step; ``t_scenario``: the
        scenario clock, out of its duration (``-`` before the scored phase)."""
        t_flight = (0.0 if self.first_step_t is None or self.last_step_t is None
                    else self.last_step_t - self.first_step_t)
        scored = self.phase == "scenario" or self.scenario_done
        return status_text(t_flight, self._scenario_time() if scored else None,
                           self.cfg.scenario.duration_s, self.actions.mode_name(),
                           self.session.armed, self.phase, self.record.last_error)

    def _scenario_time(self) -> float:
        """Scenario clock at the last control step (0 before the scenario, its duration
        after it)."""
        if self.scenario_done:
            return self.cfg.scenario.duration_s
        if self.phase == "scenario" and self.last_step_t is not None:
            return self.last_step_t - self.phase_t0
        return 0.0

    # ------------------------------------------------------------------ spin
    def _spin(self) -> None:
        now = self.session.serve(self._next_duty())
        self._decide(now)
        self.session.check_link(now)
        self.record.show_status(now, self.phase, self.status_text)
        if self.port.tlog is not None:
            self.port.tlog.flush()

    def _decide(self, now: float) -> None:
        """A control step when the telemetry for one is in, else the last setpoint again when
        the simulator or the autopilot needs one."""
        lockstep, tracker = self.cfg.lockstep, self.tracker
        ready = self.session.estimate_ready()
        if lockstep and self.session.commands.busy():
            return  # in lockstep a command takes effect between two control steps
        if ready and (tracker.ready() or self._realtime_step_due(now)):
            self._control_step(now)
            self.session.commands.poll()  # commands queued by this step leave after it
            if self._collector is not None:
                self._collector.after_step()
            return
        # lockstep, waiting for the estimate (ArduPilot's EKF: 40 s of simulated time): a
        # setpoint per tick keeps the simulator's clock at the control rate; a tick with no
        # new sample (a jittery link's repeat): hold the setpoint one more period at once, as
        # a real-time loop would; otherwise keep a lockstep SITL moving
        if self.phase == "holding" and not lockstep:
            return  # handed back: nothing more is sent
        if ((lockstep and not ready and tracker.take_attitude_tick())
                or (lockstep and tracker.not_newer)
                or now - self.last_step_wall > resend_s(lockstep, tracker.has_attitude())):
            self.port.send(self.last_setpoint)
            self.last_step_wall = now

    def _next_duty(self) -> float:
        """When (wall clock) :meth:`_decide` acts in real time with no new data: a step on a
        new attitude alone, the setpoint repeated :func:`resend_s` after the last one sent
        (none once handed back)."""
        if self.phase == "holding" and not self.cfg.lockstep:
            return math.inf
        resend = self.last_step_wall + resend_s(self.cfg.lockstep, self.tracker.has_attitude())
        if (self.tracker.has_state() and self.tracker.attitude_is_new()
                and self.session.estimate_ready()):
            return min(resend, self.last_step_wall + 1.5 * self.period)
        return resend

    def _realtime_step_due(self, now: float) -> bool:
        return (not self.cfg.lockstep and self.tracker.has_state()
                and self.tracker.attitude_is_new()
                and now - self.last_step_wall >= 1.5 * self.period)

    def _control_step(self, now: float) -> None:
        s = self.control.in_scenario_frame(self.tracker.take())
        if self.last_step_t is not None and s.t_s <= self.last_step_t:
            return
        dt = self.period if self.last_step_t is None else _measured_dt(
            s.t_s - self.last_step_t, self.period)
        self._step_s = 0.0 if self.last_step_t is None else s.t_s - self.last_step_t
        self.last_step_t = s.t_s
        if self.first_step_t is None:
            self.first_step_t = s.t_s
        self.last_step_wall = now
        s = self._advance_phase(s)
        if self.phase == "nav_takeoff":
            self._nav_takeoff_step(s)
            return
        if self.phase == "holding":
            self._holding_step(s)
            return
        try:
            step = self.control.step(s, self.phase, self.phase_t0, dt, self._step_s)
        except NonFiniteCommand:
            if self.envelope is None or self.phase not in CHECKED_PHASES:
                raise
            self._hand_back(self.envelope.non_finite(s, self.phase), s)
            return
        if self.shadow is not None:
            step = self.shadow.step(step, self.phase, self.phase_t0, dt)
        breach = (None if self.envelope is None else self.envelope.check(
            step.s, step.ref, pinned_side(step.sp, self.control.limits.thrust_range), self.phase,
            self._takeoff_point()))
        if breach is not None:
            self._log_step(step)  # the step that breached; its setpoint is not sent
            self._hand_back(breach, step.s)
            return
        msg = self.control.setpoint_message(step.sp, step.s.t_s)
        self.port.send(msg)
        self.last_setpoint = msg
        self._log_step(step)
        if self.phase == "scenario" and step.t_ref >= self.cfg.scenario.duration_s - 1e-9:
            self.scenario_done = True
            self.record.log_text(END_TEXT)
            self._enter("landing", step.s)

    def _nav_takeoff_step(self, s: VehicleState) -> None:
        """A control step during ArduCopter's NAV_TAKEOFF climb: no target (any would end the
        take-off); in lockstep a TIMESYNC request steps the simulator's clock instead."""
        nav = self.nav_takeoff
        assert nav is not None
        if self.cfg.lockstep:
            tick = lockstep_tick(self.port.packer, s.t_s)
            self.port.send(tick)
            self.last_setpoint = tick
        ref = Reference((0.0, 0.0, nav.alt_m), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), s.euler_rad[2])
        self._log_step(Step(s, 0.0, ref, NO_COMMAND, NO_STATUS, NEUTRAL_POSITION))

    def _log_step(self, step: Step) -> None:
        sp = step.sp if step.shadow is None else step.shadow  # --shadow: the law's clipping
        self.record.log_internals(step.s, step.t_ref, step.ref, step.cmd, step.status, sp,
                                  self.phase, self.session.truth, self.control.truth_anchor)
        if self.shadow is not None and self.phase == "scenario":
            self.shadow.record(step)

    # ------------------------------------------------------------------ envelope
    def _hand_back(self, breach: Breach, s: VehicleState) -> None:
        """A limit breached: the autopilot's position hold asked for at this control step
        (PX4 AUTO.LOITER, ArduCopter BRAKE), no setpoint of the law sent after it; the flight
        ends once a HEARTBEAT says the hold (:meth:`_holding_step`)."""
        self.breach = breach
        self.record.log_text(f"SMC {breach.text()}")
        if self.phase == "scenario" and not self.scenario_done:
            self.record.log_text(f"{ABORT_PREFIX} {breach.limit} at t="
                                 f"{self._scenario_time():.3f} s")
        self.session.heartbeat_mode = None  # only a HEARTBEAT after the request confirms
        self.actions.set_mode("hold")
        self._hold_asked_t = s.t_s
        self.phase = "holding"
        # lockstep only: what keeps the simulator's clock going (ignored out of OFFBOARD)
        self.last_setpoint = (lockstep_tick(self.port.packer, s.t_s) if self.actions.ardupilot()
                              else self.control.neutral_message())

    def _takeoff_point(self) -> Vec3:
        """Where the envelope's heights and fence are measured from, in the scenario's frame:
        its origin once the take-off anchored it there, else (a flight started in the air,
        ``--no-takeoff``) home, when the autopilot said it."""
        home = self.session.home
        if self.control.anchored or home is None:
            return (0.0, 0.0, 0.0)
        return frames.ned_to_enu(home[1])

    def _holding_step(self, s: VehicleState) -> None:
        """After a breach: done (FlightAborted, exit 1) once a HEARTBEAT says the hold, or
        when none did within ``hold_timeout_s``; in lockstep a tick keeps the clock going."""
        breach = self.breach
        assert breach is not None
        if self.actions.holding():
            self.held = True
            raise FlightAborted(breach.text())
        if s.t_s - self._hold_asked_t > self.cfg.hold_timeout_s:
            raise FlightAborted(f"{breach.text()}; no HEARTBEAT said the hold within "
                                f"{self.cfg.hold_timeout_s:g} s")
        if self.cfg.lockstep:
            self.port.send(self.last_setpoint)

    # ------------------------------------------------------------------ phases
    def _advance_phase(self, s: VehicleState) -> VehicleState:
        """Phase transitions, evaluated at each control step on the autopilot's clock; the
        state in the scenario's frame (it changes when the take-off point is taken)."""
        busy = self.session.commands.busy
        self._check_taken_over()
        if self.phase == "prestream":
            if self.control.hold_ref is None:
                self.phase_t0 = s.t_s
            now = self.clock()
            self.checks.start_link_window(now, s.t_s)
            if (s.t_s - self.phase_t0 >= self.cfg.prestream_s and not busy()
                    and self.checks.link_checked(now, s.t_s)):
                self._checked_or_armed(s)
        elif self.phase == "arm":
            if self.session.armed:
                self._enter(self.actions.next_phase(), s)
            elif not busy():
                self.actions.arm_refused()
        elif self.phase == "mode":
            if self.actions.in_companion_mode():
                self._enter(self.actions.next_phase(), s)
        elif self.phase == "nav_takeoff":
            self._nav_takeoff_progress(s)
        elif self.phase == "takeoff" and self.control.takeoff_over(s, self.phase_t0):
            self._enter("scenario", s)
        elif self.phase == "landing":
            self._landing(s)
        if self.phase in ("nav_takeoff", "takeoff") and not self.control.anchored:
            s = self.control.anchor_at(s)
            x, y, z = self.control.anchor
            self.record.log_text(f"SMC: take-off point (local ENU) {x:.3f} {y:.3f} {z:.3f} m")
        return s

    def _check_taken_over(self) -> None:
        """Out of OFFBOARD / GUIDED between the mode switch and the landing (an RC mode
        switch, the autopilot's failsafe): stop commanding now, never ask for the mode again.
        Seen from the HEARTBEATs once one said the mode; in the take-off and the scenario also
        from our own request's ACK (the flight never gets there otherwise)."""
        if self.phase in ("prestream", "landing", "done", "holding"):
            return
        left = self.session.left_companion_mode or (
            self.phase in TAKEN_OVER_PHASES and not self.actions.in_companion_mode())
        if left:
            self.taken_over = True
            raise FlightAborted(f"the autopilot left {self.actions.companion_mode_name()} "
                                f"(now {self.actions.mode_name()}) during the {self.phase}: "
                                "the pilot or its failsafe has the vehicle")

    def _checked_or_armed(self, s: VehicleState) -> None:
        """After the checks: done with ``--check``, else on to arming."""
        if self.cfg.check_only:
            self.phase = "done"
            self.record.say("pre-flight checks passed; nothing armed (--check)")
        else:
            self._enter(self.actions.next_phase(), s)

    def _landing(self, s: VehicleState) -> None:
        """Done once disarmed (or at once with --no-land); after ``land_timeout_s`` a normal
        disarm is asked for: PX4 refuses it until its land detector says landed (and then
        disarms by itself, COM_DISARM_LAND); never forced in the air."""
        if not self.session.armed or not self.cfg.land:
            self.phase = "done"
        elif s.t_s - self.phase_t0 > self.cfg.land_timeout_s:
            self.actions.disarm()
            self.record.warn(f"still armed {self.cfg.land_timeout_s:g} s after LAND: asked for "
                             "a normal disarm (refused while not landed)")
            self.phase = "done"

    def _nav_takeoff_progress(self, s: VehicleState) -> None:
        """ArduCopter's NAV_TAKEOFF climb (``s`` in the scenario's frame): once at the
        altitude, the take-off path (position targets) to the scenario's start; out of GUIDED,
        or not there within ``nav_takeoff_timeout_s``, the flight ends."""
        nav = self.nav_takeoff
        assert nav is not None
        height, climb = s.pos_enu_m[2], s.vel_enu_m_s[2]
        if nav.reached(height, climb) and not self.session.commands.busy():
            self.record.log_text(f"SMC: NAV_TAKEOFF climb done at {height:.3f} m")
            self._enter("takeoff", s)
            self.control.make_takeoff(s)
            return
        why = nav.failure(s.t_s, height, climb)
        if why is not None:
            raise FlightAborted(why)

    def _enter(self, phase: str, s: VehicleState) -> None:
        self.phase = phase
        self.phase_t0 = s.t_s
        if phase == "arm":
            self.actions.arm()
        elif phase == "mode":
            self.actions.set_mode("offboard")
        elif phase == "nav_takeoff":
            nav = self.nav_takeoff = self.actions.nav_takeoff(self.control.initial_pos[2], s.t_s)
            self.last_setpoint = lockstep_tick(self.port.packer, s.t_s)  # no target now
            self.record.say(f"MAV_CMD_NAV_TAKEOFF to {nav.alt_m:g} m above the take-off point "
                            "(ArduCopter flies GUIDED position targets only once airborne)")
        elif phase == "scenario":
            self.control.start_scenario()
            law = (f"controller=px4_cascade shadow={self.cfg.controller}" if self.cfg.shadow
                   else f"controller={self.cfg.controller}")
            self.record.log_text(f"{START_PREFIX} scenario={self.cfg.scenario.name} {law} "
                                 f"output={self.session.output} rate_hz={self.cfg.rate_hz:g}")
        elif phase == "landing":
            self.control.hold_end()
            self.actions.set_mode("land" if self.cfg.land else "hold")


__all__ = ["OffboardFlight"]
