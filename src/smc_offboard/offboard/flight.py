"""The offboard flight: stream, arm, OFFBOARD (PX4) or GUIDED (ArduPilot), take off, fly the
scenario, land. The I/O edge: it owns the link, the log and the clock; the control law inside is
the same object ``smc-sim`` runs.

Control steps are driven by telemetry: one step per new (attitude, local position) pair, so that
in lockstep each step sees one instant of the simulated vehicle; in real time a new attitude
alone also triggers a step once 1.5 control periods have passed (a slower position stream). dt
is measured from the autopilot's timestamps and clamped to [0.5, 2] nominal periods. Non-finite
telemetry never reaches the law; a non-finite command aborts the flight.

The output path: ``FlightConfig.output``, or when it is None the lowest-level one the autopilot
accepts, chosen from its HEARTBEAT and AUTOPILOT_VERSION (:mod:`smc_offboard.offboard.autopilot`)
before any setpoint leaves.

With ``output = position`` no law runs here: each step sends the reference as
SET_POSITION_TARGET_LOCAL_NED and the autopilot's own cascade flies it (``px4_cascade`` over
MAVLink); the logged rows carry NaN where the offboard computes no command.

Real autopilots (issues 10, 14): before streaming, the rates and attitude outputs read the
autopilot's hover throttle and limits (:mod:`smc_offboard.offboard.calibration`) and, on
ArduPilot, check GUID_OPTIONS; the flight waits for the position estimate (``ekf_timeout_s``);
PX4 1.14+ and ArduPilot switch to OFFBOARD / GUIDED before arming; the scenario's origin is
the take-off point; the take-off reference waits for a vehicle that lags it.

Ground truth: a simulator that answers the request for HIL_STATE_QUATERNION (PX4 SITL does, a
real vehicle does not) gives the true state; the scored rows are then the truth at each
control step's telemetry time (the law still sees only telemetry). When the telemetry equals
that truth to the truth's resolution at every scored step (HIL_STATE_QUATERNION's position
is quantised to 1e-7 deg, 1.1 cm; an exact estimate's telemetry is finer), the telemetry rows
are scored, checked against it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

from smc_offboard.autopilots.ardupilot_target import ArduCopterRateTarget, relaxed_s
from smc_offboard.autopilots.normalisation import FullScale
from smc_offboard.control import Controller, SlidingModeController, make_controller
from smc_offboard.control.sosmc_hw import HardwareSOSMC
from smc_offboard.control.surfaces import LinearSurface, SecondOrderSurface
from smc_offboard.core import frames
from smc_offboard.core.history import Recorder
from smc_offboard.core.params import PositionLoopParams, Scenario, VehicleParams
from smc_offboard.core.types import Command, ControlStatus, Reference, Vec3, VehicleState
from smc_offboard.offboard.ardupilot_actions import (
    MAV_CMD_NAV_TAKEOFF,
    NavTakeoff,
    lockstep_tick,
    needs_nav_takeoff,
    takeoff_altitude_m,
    takeoff_params,
)
from smc_offboard.offboard.autopilot import (
    PX4_LAST_ACTUATOR,
    FirmwareVersion,
    actuator_refusal,
    choose_output,
)
from smc_offboard.offboard.calibration import (
    GUID_THRUST_AS_THRUST,
    Limits,
    RateLimiter,
    ThrustScale,
    calibration_record,
    limits_from_params,
    params_for,
    rate_surface_delta,
    thrust_scale,
)
from smc_offboard.offboard.commands import CommandQueue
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
from smc_offboard.offboard.parameters import RETRIES as PARAM_RETRIES
from smc_offboard.offboard.parameters import TIMEOUT_S as PARAM_TIMEOUT_S
from smc_offboard.offboard.parameters import ParamClient
from smc_offboard.offboard.telemetry import TelemetryTracker, TruthTracker
from smc_offboard.sim.estimation import EulerRateDifferentiator
from smc_offboard.sim.loop import initial_state
from smc_offboard.sim.trajectories import TrajectoryFn, make_trajectory, transition
from smc_offboard.wire import flight_modes as fm
from smc_offboard.wire import link
from smc_offboard.wire.log_schema import (
    ABORT_PREFIX,
    END_TEXT,
    PHASE_BEFORE_TAKEOFF,
    PHASES,
    START_PREFIX,
)

#: In lockstep the simulator's clock stands still while it waits for a setpoint, so a peer
#: starved of CPU costs wall time, not safety: telemetry counts as lost only after this long
#: (or ``--telemetry-timeout`` if longer), i.e. when the simulator is really gone.
LOCKSTEP_TELEMETRY_TIMEOUT_S = 10.0

#: In lockstep, poll this long for the simulator's answer before sleeping: it comes within a
#: fraction of a millisecond, and a wake-up from sleep costs about as much on a small VM.
LOCKSTEP_SPIN_S = 0.002

#: Say that the position estimate is awaited once it has not come for this long.
ESTIMATE_NOTE_S = 2.0

#: Exit codes of a flight (also the CLI's).
EXIT_OK, EXIT_ABORTED, EXIT_USAGE, EXIT_LINK, EXIT_CONTROLLER = 0, 1, 2, 3, 4

#: STATUSTEXT logged when a scored phase stops before its end (no "SMC end" follows it).

#: What the metrics are computed on (metrics.json ``truth``).
TRUTH_HIL, TRUTH_TELEMETRY = "HIL_STATE_QUATERNION", "telemetry"

_NAN = math.nan
#: The logged command and internals of a step in which the offboard computes none.
NO_COMMAND = Command(_NAN, (_NAN, _NAN, _NAN))
NO_STATUS = ControlStatus((_NAN,) * 4, (_NAN,) * 4, (_NAN,) * 4, (_NAN,) * 4, (_NAN,) * 4,
                          (_NAN, _NAN, _NAN), (_NAN, _NAN, _NAN))


def _minus(a: tuple[float, float, float], b: tuple[float, float, float]) -> tuple[
        float, float, float]:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _shifted(r: Reference, by: tuple[float, float, float]) -> Reference:
    """``r`` moved by ``by`` (scenario frame -> the autopilot's local frame)."""
    p = r.pos_enu_m
    return r._replace(pos_enu_m=(p[0] + by[0], p[1] + by[1], p[2] + by[2]))


def _measured_dt(dt: float, period: float) -> float:
    """The step's dt: the nominal period when the timestamps agree with it to within 5 %
    (millisecond timestamps carry rounding), else the measured one clamped to [0.5, 2] periods."""
    if abs(dt - period) <= 0.05 * period:
        return period
    return min(max(dt, 0.5 * period), 2.0 * period)


class FlightAborted(Exception):
    """The flight could not go on; ``exit_code`` says why in the CLI's terms."""

    def __init__(self, reason: str, exit_code: int = EXIT_ABORTED) -> None:
        super().__init__(reason)
        self.exit_code = exit_code


@dataclass(frozen=True)
class FlightConfig:
    scenario: Scenario
    controller: str
    output: str | None = None  # None: what the autopilot accepts (autopilot.choose_output)
    rate_hz: float = 250.0
    takeoff: bool = True
    land: bool = True
    lockstep: bool = False
    euler_rates: str = "differentiated"
    heartbeat_timeout_s: float = 10.0
    telemetry_timeout_s: float = 1.0
    version_timeout_s: float = 2.0  # wait for AUTOPILOT_VERSION at most this long
    prestream_s: float = 1.2
    takeoff_speed_m_s: float = 0.5
    settle_s: float = 2.0
    land_timeout_s: float = 60.0
    #: wait this long for the autopilot's position estimate (ArduPilot: EKF origin and home;
    #: arming is refused before) and retry a refused arming within it
    ekf_timeout_s: float = 90.0
    #: ArduPilot without GUID_OPTIONS bit 3: set it (PARAM_SET) and restore it afterwards
    set_guid_options: bool = False
    #: the take-off reference waits while the vehicle lags it by more than this (m, rad)
    takeoff_lag_m: float = 0.5
    takeoff_lag_rad: float = 0.5
    takeoff_yaw_rate_rad_s: float = 0.5
    takeoff_stall_s: float = 30.0  # ... and gives up after waiting this long at a stretch
    #: the take-off climbs this high straight up, heading held, before it moves and turns
    #: towards the scenario's initial state (a vehicle still on the ground, e.g. in
    #: ArduCopter's 2.5 s arming delay, must not be asked to tilt or turn)
    takeoff_climb_m: float = 1.0
    #: ArduCopter with the position output: MAV_CMD_NAV_TAKEOFF to the scenario's start height
    #: first (:mod:`~smc_offboard.offboard.ardupilot_actions`), the climb given this long
    #: (autopilot time, from the command) to get there
    nav_takeoff_timeout_s: float = 30.0


@dataclass
class FlightResult:
    """``history``: the scored rows, on ``truth`` (TRUTH_HIL or TRUTH_TELEMETRY);
    ``telemetry_history``: the same steps as the controller saw them; ``truth_check``: what
    the telemetry was checked against when it is scored as the truth; ``output`` and
    ``output_reason``: the output path flown and why; ``autopilot_version``: what
    AUTOPILOT_VERSION said (None: not asked or no answer); ``calibration``: what was read from
    the autopilot and applied (rates / attitude outputs, else None); ``anchor_enu_m``: the
    take-off point in the autopilot's local frame (None without a take-off)."""

    history: dict[str, Any]
    scenario_completed: bool
    wall_s: float
    link_stats: dict[str, Any] = field(default_factory=dict)
    truth: str = TRUTH_TELEMETRY
    truth_check: str | None = None
    telemetry_history: dict[str, Any] | None = None
    output: str = ""
    output_reason: str = ""
    autopilot_version: str | None = None
    calibration: dict[str, Any] | None = None
    anchor_enu_m: tuple[float, float, float] | None = None


def matches_truth(s: VehicleState, truth: VehicleState) -> bool:
    """``s`` equals ``truth`` to HIL_STATE_QUATERNION's resolution (half a quantum of position
    and velocity; attitude and rates to float32 precision)."""
    xy = 0.5 * link.HIL_LAT_RESOLUTION_M + 1e-6
    lim = (xy, xy, 0.5 * link.HIL_ALT_RESOLUTION_M + 1e-6)
    v = 0.5 * link.HIL_VEL_RESOLUTION_M_S + 1e-6
    for a, b, tol in zip(s.pos_enu_m, truth.pos_enu_m, lim, strict=True):
        if not abs(a - b) <= tol:
            return False
    if not all(abs(a - b) <= v for a, b in zip(s.vel_enu_m_s, truth.vel_enu_m_s, strict=True)):
        return False
    ea, eb = s.euler_rad, truth.euler_rad
    if not (abs(ea[0] - eb[0]) <= 1e-5 and abs(ea[1] - eb[1]) <= 1e-5
            and abs(math.remainder(ea[2] - eb[2], math.tau)) <= 1e-5):
        return False
    return all(abs(a - b) <= 1e-5 * (1.0 + abs(b))
               for a, b in zip(s.rates_flu_rad_s, truth.rates_flu_rad_s, strict=True))


class MavlinkPort:
    """A pymavlink connection and the ``.tlog`` that records everything crossing it."""

    def __init__(self, conn: Any, tlog: link.TlogWriter | None, address: str) -> None:
        self.conn = conn
        self.tlog = tlog
        self.address = address
        self.packer = link.packer()

    def send(self, msg: Any) -> None:
        self.conn.mav.send(msg)
        if self.tlog is not None:
            self.tlog.write(msg)

    def log_only(self, msg: Any) -> None:
        """Record a message in the log without sending it (controller internals)."""
        if self.tlog is not None:
            self.tlog.write(link.pack(self.packer, msg))

    def receive(self, timeout_s: float, spin_s: float = 0.0) -> list[Any]:
        """Every message that arrives within ``timeout_s`` and all queued after it, logged."""
        msgs = link.receive(self.conn, timeout_s, spin_s)
        if self.tlog is not None:
            for msg in msgs:
                if msg.get_type() != "BAD_DATA":
                    self.tlog.write(msg)
        return msgs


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
        self.vehicle = vehicle
        self.fs = FullScale.of(vehicle)
        self._gains, self._position_loop = gains, position_loop
        #: SET_ATTITUDE_TARGET's scale and limits, from the autopilot's parameters (rates and
        #: attitude outputs); None until read
        self.limits = Limits()
        self.scale: ThrustScale | None = None
        self.params: ParamClient | None = None
        self.params_read: dict[str, float] = {}
        self.rate_limiter = RateLimiter(self.limits)
        #: ArduCopter's integrated attitude target under the rates output, predicted
        self.ap_target: ArduCopterRateTarget | None = None
        self.warnings: list[str] = []
        self.rate_surfaces: list[str] = []  # what _match_rate_loop changed
        self._restore: tuple[str, float] | None = None  # a parameter set by us, old value
        #: where the scenario's origin is in the autopilot's local frame (ENU): the take-off
        #: point, not the local origin (PX4 1.14+ SIH: 1-2 m off the ground)
        self.anchor: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.truth_anchor: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.anchored = False
        self._armed_at_start = False
        self.origin_seen = False
        self._estimate_noted = False
        self._estimate_since: float | None = None
        self._first_attitude_t: float | None = None
        self._next_origin_request = -math.inf
        self._arm_retry_at: float | None = None
        self._last_statustext = ""
        self._takeoff_frozen_s = self._takeoff_stall_s = 0.0
        self.takeoff_path_s = 0.0
        self._step_s = 0.0
        self._arm_noted = False
        #: The law, or None when the autopilot's own cascade flies the reference (position).
        self.ctrl: Controller | None = None if cfg.output == "position" else make_controller(
            cfg.controller, gains, vehicle, position_loop)  # type: ignore[arg-type]
        self.status_line = status_line
        self.notify = notify
        self.clock = clock
        #: The output path (None until chosen, when cfg.output is None) and why.
        self.output: str | None = cfg.output
        self.output_reason = "--output" if cfg.output is not None else ""
        if cfg.controller == "px4_cascade" and cfg.output == "position":
            self.output_reason = "--controller px4_cascade: the autopilot's cascade flies it"
        self.autopilot_version: FirmwareVersion | None = None
        self.tracker = TelemetryTracker(max(cfg.telemetry_timeout_s, LOCKSTEP_TELEMETRY_TIMEOUT_S)
                                        if cfg.lockstep else cfg.telemetry_timeout_s)
        self.commands = CommandQueue(port.send, clock)
        self.differentiator = EulerRateDifferentiator()
        self.period = 1.0 / cfg.rate_hz
        self.traj = make_trajectory(cfg.scenario.trajectory)
        init = initial_state(cfg.scenario)
        self.initial_pos = (init[0], init[1], init[2])
        self.recorder = Recorder()
        self.truth = TruthTracker()
        self.truth_recorder = Recorder()
        self.home: link.Home | None = None
        self._telemetry_is_truth = True
        self.target: tuple[int, int] | None = None
        self.autopilot = fm.MAV_AUTOPILOT_PX4
        self.armed = False
        self.custom_mode = 0
        self.phase = "connect"
        self.phase_t0 = 0.0
        self.hold_ref: Reference | None = None
        self.takeoff_traj: TrajectoryFn | None = None
        self.takeoff_end = 0.0
        self.last_step_t: float | None = None
        self.first_step_t: float | None = None
        self.started: float | None = None
        self.last_step_wall = -math.inf
        self.last_setpoint: Any = None
        self.scenario_done = False
        self._next_heartbeat = -math.inf  # wall clock
        self._next_status = -math.inf
        self._status_phase = ""
        self._last_error = 0.0

    # ------------------------------------------------------------------ top level
    def run(self) -> FlightResult:
        self.started = self.clock()
        self._wait_heartbeat()
        self._armed_at_start = self.armed  # already flying: the take-off point is home
        self._choose_output()
        self._calibrate()
        self._request_streams()
        # a neutral setpoint until the first control step: it also starts a lockstep SITL,
        # which streams nothing before a setpoint arrives (ignored outside OFFBOARD)
        neutral: Setpoint
        if self.output == "actuator":
            neutral = ActuatorSetpoint((0.0, 0.0, 0.0, 0.0), False)
        elif self.output == "position":
            neutral = NEUTRAL_POSITION
        else:
            neutral = AttitudeSetpoint(IGNORE_BODY_RATES, (1.0, 0.0, 0.0, 0.0),
                                       (0.0, 0.0, 0.0), 0.0, False)
        self.last_setpoint = self._setpoint_message(neutral, 0.0)
        self.phase = "prestream"
        while self.phase != "done":
            self._spin()
        return self.result()

    def scored_steps(self) -> int:
        """Control steps recorded in the scored phase so far."""
        return len(self.recorder.rows)

    def result(self) -> FlightResult:
        """The scored phase so far (all of it after :meth:`run`; after an interruption, what
        was flown, ``scenario_completed`` saying whether it reached its end). Scored on the
        truth when it came for (nearly) every scored step, else on the telemetry."""
        wall_s = 0.0 if self.started is None else self.clock() - self.started
        tel = self.recorder.arrays()
        n_tel, n_truth = len(self.recorder.rows), len(self.truth_recorder.rows)
        if n_truth < 2 or n_truth < 0.9 * n_tel:
            res = FlightResult(tel, self.scenario_done, wall_s, self._stats())
        elif self._telemetry_is_truth and n_truth == n_tel:
            res = FlightResult(tel, self.scenario_done, wall_s, self._stats(),
                               TRUTH_TELEMETRY, TRUTH_HIL, tel)
        else:
            res = FlightResult(self.truth_recorder.arrays(), self.scenario_done, wall_s,
                               self._stats(), TRUTH_HIL, None, tel)
        version = None if self.autopilot_version is None else str(self.autopilot_version)
        return replace(res, output=self.output or "", output_reason=self.output_reason,
                       autopilot_version=version, calibration=self.calibration(),
                       anchor_enu_m=self.anchor if self.anchored else None)

    def calibration(self) -> dict[str, Any] | None:
        """metrics.json ``calibration`` (rates and attitude outputs): the hover throttle and
        limits used, the parameters read, the warnings, the share of rate-limited steps."""
        if self.scale is None:
            return None
        lim = self.rate_limiter
        return calibration_record(self.limits, self.scale, self.params_read,
                                  rate_limited_fraction=(lim.limited_steps / lim.steps
                                                         if lim.steps else 0.0),
                                  rate_surfaces=list(self.rate_surfaces),
                                  warnings=list(self.warnings))

    def abort_to_safe_mode(self, reason: str = "") -> str:
        """Best effort after a fault: stop commanding, ask for land (or hold with --no-land);
        a scored phase cut short gets ``SMC aborted: reason`` in the log (and no "SMC end").

        Returns what was done, for the one-line exit message."""
        if self.phase == "scenario" and not self.scenario_done:
            self._log_text(f"{ABORT_PREFIX} {reason or 'stopped'} at t="
                           f"{self._scenario_time():.3f} s")
        if self.target is None or self.phase in ("connect", "prestream", "arm"):
            return "nothing was flying"
        which = "land" if self.cfg.land else "hold"
        try:
            self._set_mode(which, wait=False)
        except OSError as exc:
            return f"could not ask the autopilot to {which}: {exc}"
        return f"asked the autopilot to {which}"

    # ------------------------------------------------------------------ link
    def _wait_heartbeat(self) -> None:
        deadline = self.clock() + self.cfg.heartbeat_timeout_s
        while self.clock() < deadline:
            self._heartbeat_out()
            found = [m for m in self.port.receive(0.1) if m.get_type() == "HEARTBEAT"
                     and m.autopilot != 8 and m.type not in (6, 18)]  # not a GCS, companion
            if not found:
                continue
            msg = found[0]
            self.target = (msg.get_srcSystem(), msg.get_srcComponent())
            self.autopilot = msg.autopilot
            self.commands.target = self.target
            self._on_message(msg)
            return
        raise FlightAborted(f"no autopilot heartbeat on {self.port.address} within "
                            f"{self.cfg.heartbeat_timeout_s:g} s", EXIT_LINK)

    def _choose_output(self) -> None:
        """Ask a PX4 for its version; take the output the autopilot accepts (when --output was
        not given) and say why; refuse an --output actuator it cannot take (exit 2)."""
        if self.autopilot == fm.MAV_AUTOPILOT_PX4 and self.output != "position":
            self._query_version()
        if self.output is None:
            choice = choose_output(self.autopilot, self.autopilot_version,
                                   self.cfg.version_timeout_s)
            self.output, self.output_reason = choice.mode, choice.reason
            if self.notify is not None:
                self.notify(f"output {choice.mode}: {choice.reason}")
        elif self.output == "actuator":
            refusal = actuator_refusal(self.autopilot, self.autopilot_version)
            if refusal is not None:
                raise FlightAborted(refusal, EXIT_USAGE)

    def _query_version(self) -> None:
        """AUTOPILOT_VERSION by MAV_CMD_REQUEST_MESSAGE; if that is refused, or nothing came
        within half the wait, by link.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES; at most
        ``version_timeout_s`` in all. Optional: a refusal or silence is no error."""
        request = link.MAV_CMD_REQUEST_MESSAGE
        t0 = self.clock()
        deadline, fallback_at = t0 + self.cfg.version_timeout_s, t0 + 0.5 * (
            self.cfg.version_timeout_s)
        self.commands.submit(request, (float(link.MESSAGE_IDS["AUTOPILOT_VERSION"]),),
                             optional=True)
        fell_back = False
        while self.autopilot_version is None and self.clock() < deadline:
            self._heartbeat_out()
            for msg in self.port.receive(0.01):
                self._on_message(msg)
            self.commands.poll()
            refused = self.commands.result_of(request) not in (None, link.MAV_RESULT_ACCEPTED,
                                                               link.MAV_RESULT_IN_PROGRESS)
            if not fell_back and (refused or self.clock() >= fallback_at):
                self.commands.cancel(request)
                self.commands.submit(link.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, (1.0,),
                                     optional=True)
                fell_back = True
        self.commands.cancel(request)
        self.commands.cancel(link.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES)

    # ------------------------------------------------------------------ parameters
    def _warn(self, text: str) -> None:
        """One clear line on stderr (also with --quiet) and in the log."""
        self.warnings.append(text)
        if self.notify is not None:
            self.notify(f"warning: {text}")
        self._log_text(f"SMC warning: {text}")

    def _say(self, text: str) -> None:
        if self.notify is not None:
            self.notify(text)
        self._log_text(f"SMC: {text}")

    def _param_exchange(self, until: Callable[[], bool], budget_s: float) -> None:
        """Serve the link (heartbeat, messages, parameter retries) until ``until()`` or
        ``budget_s`` has passed."""
        assert self.params is not None
        deadline = self.clock() + budget_s
        while not until() and self.clock() < deadline:
            self._heartbeat_out()
            for msg in self.port.receive(0.01):
                self._on_message(msg)
            self.params.poll()
            self.commands.poll()

    def _calibrate(self) -> None:
        """Rates and attitude outputs: read the autopilot's hover throttle and limits, scale
        SET_ATTITUDE_TARGET's thrust to its hover throttle, keep tilt within its limit; on
        ArduPilot check GUID_OPTIONS bit 3 (thrust as thrust)."""
        if self.output not in ("rates", "attitude") or self.target is None:
            return
        names = params_for(self.autopilot)
        self.params = ParamClient(self.port.send, self.clock, self.target,
                                  bytewise=self.autopilot == fm.MAV_AUTOPILOT_PX4)
        self.params.read(names)
        self._param_exchange(lambda: not self.params.busy(),  # type: ignore[union-attr]
                             (PARAM_RETRIES + 1) * PARAM_TIMEOUT_S + 0.5)
        self.params_read = {n: self.params.values[n] for n in names if n in self.params.values}
        self.limits = limits_from_params(self.autopilot, self.params_read)
        if self.autopilot == fm.MAV_AUTOPILOT_ARDUPILOTMEGA:
            self._check_guid_options()
        self.scale = thrust_scale(self.vehicle, self.limits)
        self.rate_limiter = RateLimiter(self.limits)
        gain = self.limits.attitude_gain
        if (self.output == "rates" and self.autopilot == fm.MAV_AUTOPILOT_ARDUPILOTMEGA
                and all(math.isfinite(k) for k in gain)):
            self.ap_target = ArduCopterRateTarget(gain)
        if self.scale.warning is not None:
            self._warn(self.scale.warning)
        tilt = self.limits.tilt_max_rad
        if tilt < self._position_loop.max_tilt_rad and self.ctrl is not None:
            # the flat map's tilt clamp at the autopilot's (ANGLE_MAX, MPC_TILTMAX_AIR)
            loop = replace(self._position_loop, max_tilt_rad=tilt)
            self.ctrl = make_controller(self.cfg.controller, self._gains, self.vehicle,
                                        loop)  # type: ignore[arg-type]
        self._match_rate_loop()

    def _match_rate_loop(self) -> None:
        """``rates`` on PX4 1.14+ and ArduPilot: the manifold rates' slope at zero error kept
        within what the autopilot's rate loop is tuned to follow, its attitude gain MC_*_P or
        ATC_ANG_*_P (:func:`rate_surface_delta`; on ArduCopter its own angle loop is
        cancelled, :mod:`~smc_offboard.autopilots.ardupilot_target`). PX4 <= 1.13 (the
        built-in SITL, whose rate loop follows the law's own slope) keeps the law as it is."""
        ctrl = self.ctrl
        if self.output != "rates" or not self._mode_first():
            return
        slopes = self.limits.attitude_gain
        if isinstance(ctrl, HardwareSOSMC):
            ctrl.follow_rate_loop(slopes, integrates_rates=(
                self.autopilot == fm.MAV_AUTOPILOT_ARDUPILOTMEGA and self.ap_target is None))
            self.rate_surfaces = [f"{a} slope <= {k:g} /s" for a, k in
                                  zip(("phi", "theta", "psi"), slopes, strict=True)
                                  if math.isfinite(k)]
            if self.rate_surfaces:
                self._say("rates: the manifold's slope kept within what the autopilot's rate "
                          f"input follows ({', '.join(self.rate_surfaces)})")
            return
        if not isinstance(ctrl, SlidingModeController):
            return
        surfaces = list(ctrl.surfaces)
        changed = []
        for i, k in zip((1, 2, 3), slopes, strict=True):
            sf = surfaces[i]
            if isinstance(sf, SecondOrderSurface):
                delta = rate_surface_delta(sf.c, sf.delta, k)
                if delta != sf.delta:
                    surfaces[i] = SecondOrderSurface(sf.c, delta)
                    changed.append(f"{'phi theta psi'.split()[i - 1]} {delta:.3g} rad")
            elif isinstance(sf, LinearSurface) and sf.lam > k:
                surfaces[i] = LinearSurface(k)  # FOSMC: sigma = e' + lambda e
                changed.append(f"{'phi theta psi'.split()[i - 1]} lambda {k:g} /s")
        if changed:
            ctrl.surfaces = tuple(surfaces)
            self.rate_surfaces = changed
            self._say("rates: the manifold's slope kept within what the autopilot's rate "
                      f"input follows ({', '.join(changed)})")

    def _check_guid_options(self) -> None:
        assert self.params is not None
        g = self.limits.guid_options
        if g is not None and g & GUID_THRUST_AS_THRUST:
            return
        what = ("GUID_OPTIONS could not be read" if g is None else
                f"GUID_OPTIONS = {g} has no bit 3 ({GUID_THRUST_AS_THRUST})")
        if not self.cfg.set_guid_options or g is None:
            raise FlightAborted(
                f"{what}: ArduCopter would take SET_ATTITUDE_TARGET's thrust as a climb rate; "
                f"set GUID_OPTIONS to {(g or 0) | GUID_THRUST_AS_THRUST} or pass "
                f"--set-guid-options (set for the flight, restored afterwards)", EXIT_USAGE)
        new = g | GUID_THRUST_AS_THRUST
        self.params.set("GUID_OPTIONS", float(new))
        self._param_exchange(lambda: not self.params.busy(),  # type: ignore[union-attr]
                             (PARAM_RETRIES + 1) * PARAM_TIMEOUT_S + 0.5)
        if self.params.values.get("GUID_OPTIONS") != float(new):
            raise FlightAborted(f"{what} and setting it to {new} was not confirmed "
                                "(no PARAM_VALUE with the new value)")
        self._restore = ("GUID_OPTIONS", float(g))
        self.limits = replace(self.limits, guid_options=new)
        self.params_read["GUID_OPTIONS"] = float(new)
        self._say(f"GUID_OPTIONS set to {new} (was {g}; restored at the end)")

    def restore_parameters(self) -> str | None:
        """Put back a parameter this flight set (also after an abort); what was done, or
        None when there was nothing to restore."""
        if self._restore is None or self.params is None:
            return None
        name, old = self._restore
        self._restore = None
        self.params.set(name, old)
        try:
            self._param_exchange(lambda: not self.params.setting(name),  # type: ignore[union-attr]
                                 (PARAM_RETRIES + 1) * PARAM_TIMEOUT_S + 0.5)
        except (OSError, FlightAborted) as exc:
            return f"could not restore {name} to {old:g}: {exc}"
        if self.params.values.get(name) == old:
            text = f"{name} restored to {old:g}"
            self._log_text(f"SMC: {text}")
            return text
        return f"could not restore {name} to {old:g} (not confirmed): set it by hand"

    def _request_streams(self) -> None:
        interval_us = 1e6 / self.cfg.rate_hz
        # ATTITUDE_QUATERNION: used if sent; HIL_STATE_QUATERNION: a simulator's ground truth,
        # for the metrics (with HOME_POSITION, the origin of its lat / lon)
        for name in ("ATTITUDE", "LOCAL_POSITION_NED", "HIL_STATE_QUATERNION"):
            self.commands.submit(link.MAV_CMD_SET_MESSAGE_INTERVAL,
                                 (link.MESSAGE_IDS[name], interval_us), optional=True)
        self.commands.submit(link.MAV_CMD_REQUEST_MESSAGE, (link.MESSAGE_IDS["HOME_POSITION"],),
                             optional=True)
        self.commands.submit(link.MAV_CMD_SET_MESSAGE_INTERVAL,
                             (link.MESSAGE_IDS["EXTENDED_SYS_STATE"], 2e5), optional=True)

    def _heartbeat_out(self) -> None:
        now = self.clock()
        if now >= self._next_heartbeat:
            self.port.send(link.heartbeat_onboard())
            self._next_heartbeat = now + 1.0

    def _spin(self) -> None:
        self._heartbeat_out()
        wait, spin = (0.002, LOCKSTEP_SPIN_S) if self.cfg.lockstep else (0.0005, 0.0)
        self.tracker.not_newer = False
        for msg in self.port.receive(wait, spin):
            self._on_message(msg)  # all that has arrived, then one decision
        now = self.clock()
        self.commands.poll()
        if self.cfg.lockstep and self.commands.busy():
            pass  # in lockstep a command takes effect between two control steps
        elif self._estimate_ready() and (self.tracker.ready() or self._realtime_step_due(now)):
            self._control_step(now)
            self.commands.poll()  # commands queued by this step leave after its setpoint
        elif (self.cfg.lockstep and not self._estimate_ready()
              and self.tracker.take_attitude_tick()):
            # waiting for the estimate (ArduPilot's EKF: 40 s of simulated time): a setpoint
            # per tick keeps the simulator's clock at the control rate
            self.port.send(self.last_setpoint)
            self.last_step_wall = now
        elif self.cfg.lockstep and self.tracker.not_newer:
            # the tick brought no new sample (a jittery link's repeat): hold the setpoint one
            # more period at once, as a real-time loop would, instead of after the stall wait
            self.port.send(self.last_setpoint)
            self.last_step_wall = now
        elif now - self.last_step_wall > 0.1:
            self.port.send(self.last_setpoint)  # keep a lockstep SITL moving
            self.last_step_wall = now
        if self.tracker.has_state() and self.phase != "connect":
            reason = self.tracker.stale(now)
            if reason is not None:
                raise FlightAborted(f"telemetry lost: {reason}", EXIT_LINK)
        if not self._estimate_ready():
            self._wait_for_estimate(now)
        self._status(now)
        if self.port.tlog is not None:
            self.port.tlog.flush()

    def _estimate_ready(self) -> bool:
        """The autopilot has a position estimate: LOCAL_POSITION_NED (which PX4 and ArduPilot
        send only once their estimator has an origin), on ArduPilot also its EKF origin or
        home (GPS_GLOBAL_ORIGIN / HOME_POSITION; arming is refused before)."""
        if not self.tracker.has_state():
            return False
        if self.autopilot == fm.MAV_AUTOPILOT_ARDUPILOTMEGA:
            return self.origin_seen or self.home is not None
        return True

    def _wait_for_estimate(self, now: float) -> None:
        """Before the estimate: say so once, ask again for the origin and home every 2 s, give
        up after ``ekf_timeout_s`` (after ``heartbeat_timeout_s + 5`` when not even ATTITUDE
        comes, i.e. no telemetry at all)."""
        waited = now - self.commands.created
        if self.cfg.lockstep and self.tracker.has_attitude():  # the simulator's time counts
            if self._first_attitude_t is None:
                self._first_attitude_t = self.tracker.attitude_time()
            waited = self.tracker.attitude_time() - self._first_attitude_t
        if not self.tracker.has_attitude() and self.autopilot != fm.MAV_AUTOPILOT_ARDUPILOTMEGA:
            if waited > self.cfg.heartbeat_timeout_s + 5.0:
                raise FlightAborted("no ATTITUDE and LOCAL_POSITION_NED telemetry", EXIT_LINK)
            return
        if self._estimate_since is None:
            self._estimate_since = now
        quick = self.autopilot != fm.MAV_AUTOPILOT_ARDUPILOTMEGA  # ArduPilot's takes 20-40 s
        if not self._estimate_noted and (not quick or now - self._estimate_since
                                         > ESTIMATE_NOTE_S):
            self._estimate_noted = True
            self._say(f"waiting for the autopilot's position estimate (EKF origin and home, "
                      f"LOCAL_POSITION_NED) up to {self.cfg.ekf_timeout_s:g} s")
        if waited > self.cfg.ekf_timeout_s:
            missing = ("LOCAL_POSITION_NED" if not self.tracker.has_state()
                       else "its EKF origin or home (GPS_GLOBAL_ORIGIN / HOME_POSITION)")
            raise FlightAborted(f"no position estimate within {self.cfg.ekf_timeout_s:g} s: "
                                f"the autopilot sent no {missing} (--ekf-timeout)", EXIT_LINK)
        if now >= self._next_origin_request and not self.commands.busy():
            self._next_origin_request = now + 2.0
            for name in ("GPS_GLOBAL_ORIGIN", "HOME_POSITION"):
                self.commands.submit(link.MAV_CMD_REQUEST_MESSAGE, (link.MESSAGE_IDS[name],),
                                     optional=True)

    def _realtime_step_due(self, now: float) -> bool:
        return (not self.cfg.lockstep and self.tracker.has_state()
                and self.tracker.attitude_is_new()
                and now - self.last_step_wall >= 1.5 * self.period)

    def _on_message(self, msg: Any) -> None:
        mtype = msg.get_type()
        if mtype == "BAD_DATA":
            self.tracker.stats.count("BAD_DATA")
            return
        if self.target is None or (msg.get_srcSystem(), msg.get_srcComponent()) != self.target:
            return
        self.tracker.stats.count(mtype)
        self.tracker.stats.sequence(msg.get_seq())
        now = self.clock()
        if mtype == "ATTITUDE" or mtype == "ATTITUDE_QUATERNION":
            dec = (link.attitude_enu(msg) if mtype == "ATTITUDE"
                   else link.attitude_quaternion_enu(msg))
            if dec is None:
                self.tracker.stats.rejected += 1
            else:
                self.tracker.attitude(msg.time_boot_ms * 1e-3, dec[0], dec[1], now)
        elif mtype == "LOCAL_POSITION_NED":
            dec = link.local_position_enu(msg)
            if dec is None:
                self.tracker.stats.rejected += 1
            else:
                self.tracker.position(msg.time_boot_ms * 1e-3, dec[0], dec[1], now)
        elif mtype == "HIL_STATE_QUATERNION":
            truth = None if self.home is None else link.hil_state_enu(msg, self.home)
            if truth is not None:
                t, pos, vel, euler, rates = truth
                self.truth.add(VehicleState(t, pos, vel, euler, rates))
        elif mtype == "AUTOPILOT_VERSION":
            self.autopilot_version = (FirmwareVersion.decode(msg.flight_sw_version)
                                      or self.autopilot_version)
        elif mtype == "HOME_POSITION":
            self.home = link.home_position(msg) or self.home
        elif mtype == "GPS_GLOBAL_ORIGIN":
            self.origin_seen = True
        elif mtype == "PARAM_VALUE":
            if self.params is not None:
                self.params.on_param_value(msg)
        elif mtype == "STATUSTEXT":
            self._last_statustext = link.statustext_str(msg)
        elif mtype == "HEARTBEAT":
            self.armed = bool(msg.base_mode & fm.MAV_MODE_FLAG_SAFETY_ARMED)
            self.custom_mode = msg.custom_mode
        elif mtype == "COMMAND_ACK":
            accepted = self.commands.on_ack(msg.command, msg.result)
            if accepted is not None:  # take effect now; the next HEARTBEAT confirms
                self._accepted(msg.command, accepted)

    def _accepted(self, command: int, p: tuple[float, ...]) -> None:
        if command == link.MAV_CMD_COMPONENT_ARM_DISARM:
            self.armed = p[0] == 1.0
        elif command == link.MAV_CMD_DO_SET_MODE:
            if self.autopilot == fm.MAV_AUTOPILOT_ARDUPILOTMEGA:
                self.custom_mode = int(p[1])
            else:
                self.custom_mode = fm.px4_custom_mode(int(p[1]), int(p[2]))

    # ------------------------------------------------------------------ control
    def _control_step(self, now: float) -> None:
        s = self._in_scenario_frame(self.tracker.take())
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
        sp: Setpoint
        if self.ctrl is None:  # the autopilot's cascade flies the reference
            t_ref, ref = self._reference(s)
            cmd, status = NO_COMMAND, NO_STATUS
            sp = position_setpoint(_shifted(ref, self.anchor))
        else:
            if self.cfg.euler_rates == "differentiated":
                s = s._replace(euler_rates_rad_s=self.differentiator.update(s.t_s,
                                                                             s.euler_rad))
            t_ref, ref = self._reference(s)
            cmd, status = self.ctrl.update(t_ref, s, ref, dt)
            if not all(math.isfinite(v) for v in (cmd.thrust_n, *cmd.torque_flu_nm)):
                raise FlightAborted(f"controller fault: non-finite command at t = {s.t_s:.3f} "
                                    "s", EXIT_CONTROLLER)
            assert self.output is not None
            sp = self._make_setpoint(s, cmd, status, dt)
        msg = self._setpoint_message(sp, s.t_s)
        self.port.send(msg)
        self.last_setpoint = msg
        self._log_internals(s, t_ref, ref, cmd, status, sp)
        if self.phase == "scenario" and t_ref >= self.cfg.scenario.duration_s - 1e-9:
            self.scenario_done = True
            self._log_text(END_TEXT)
            self._enter("landing", s)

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
        self._log_internals(s, 0.0, ref, NO_COMMAND, NO_STATUS, NEUTRAL_POSITION)

    def _make_setpoint(self, s: VehicleState, cmd: Command, status: ControlStatus,
                       dt: float) -> Setpoint:
        """The output's setpoint; SET_ATTITUDE_TARGET scaled to the autopilot's hover throttle,
        its tilt and body rates kept within the autopilot's limits; on ArduCopter the rates
        cancel its angle loop on its own integrated target (:mod:`.ardupilot_target`)."""
        assert self.output is not None
        if self.scale is None:
            return make_setpoint(self.output, cmd, status, self.fs)
        fs = replace(self.fs, thrust_n=self.scale.full_scale_n)
        sp = make_setpoint(self.output, cmd, status, fs, self.limits.tilt_max_rad,
                           self.limits.thrust_range, self._feedforward())
        if isinstance(sp, AttitudeSetpoint) and self.output == "rates":
            rates = sp.body_rates_frd_rad_s
            tgt = self.ap_target
            if tgt is not None and self._arducopter_relaxed(s):
                tgt.relax()
            elif tgt is not None:
                rates = frames.flu_to_frd(tgt.rates(s.euler_rad, frames.frd_to_flu(rates), dt))
            rates = self.rate_limiter(rates, dt)
            if tgt is not None:
                tgt.sent(frames.frd_to_flu(rates))
            sp = replace(sp, body_rates_frd_rad_s=rates)
        return sp

    def _arducopter_relaxed(self, s: VehicleState) -> bool:
        """Whether ArduCopter holds its attitude target on the vehicle now: before the
        take-off, and through its arming delay and spool-up after arming on the ground
        (:func:`~smc_offboard.autopilots.ardupilot_target.relaxed_s` from the arming)."""
        if self.phase not in ("takeoff", "scenario"):
            return True
        return (self.phase == "takeoff" and not self._armed_at_start
                and s.t_s - self.phase_t0 < relaxed_s(self.params_read))

    def _feedforward(self) -> tuple[Vec3, Vec3, str] | None:
        """The ``attitude`` output's Euler-rate feed-forward, for a controller that gives one
        (``sosmc_hw``): through ArduCopter's body rates, or PX4's yaw rate and the lead of its
        attitude P (:func:`~smc_offboard.offboard.outputs.attitude_feedforward`)."""
        if self.output != "attitude" or not isinstance(self.ctrl, HardwareSOSMC):
            return None
        style = "body_rates" if self.autopilot == fm.MAV_AUTOPILOT_ARDUPILOTMEGA else "lead"
        return self.ctrl.euler_rate_ff, self.limits.attitude_gain, style

    def _in_scenario_frame(self, s: VehicleState) -> VehicleState:
        """Telemetry relative to the take-off point (the scenario's origin)."""
        if not self.anchored:
            return s
        return s._replace(pos_enu_m=_minus(s.pos_enu_m, self.anchor))

    def _setpoint_message(self, sp: Setpoint, t_s: float) -> Any:
        assert self.target is not None
        if isinstance(sp, ActuatorSetpoint):
            return link.actuator_control_target(int(t_s * 1e6), self.target, sp.controls)
        if isinstance(sp, PositionSetpoint):
            return link.position_target_local_ned(int(t_s * 1e3), self.target, sp.type_mask,
                                                  sp.pos_ned_m, sp.vel_ned_m_s, sp.acc_ned_m_s2,
                                                  sp.yaw_ned_rad)
        return link.attitude_target(int(t_s * 1e3), self.target, sp.type_mask, sp.q_ned_frd,
                                    sp.body_rates_frd_rad_s, sp.thrust)

    def _reference(self, s: VehicleState) -> tuple[float, Reference]:
        if self.phase == "scenario":
            t = s.t_s - self.phase_t0
            return t, self.traj(t)
        if self.phase == "takeoff" and self.takeoff_traj is not None:
            return self._takeoff_reference(s)
        if self.hold_ref is None:
            self.hold_ref = Reference(s.pos_enu_m, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                                      s.euler_rad[2])
        return 0.0, self.hold_ref

    def _takeoff_reference(self, s: VehicleState) -> tuple[float, Reference]:
        """The take-off path's reference; its clock waits (the reference holds still) while
        the vehicle lags it by more than ``takeoff_lag_m`` / ``takeoff_lag_rad``, e.g. on the
        ground while the motors spool up, so that it never lifts off into a reference that
        ran away (ArduCopter took 2.6 s to leave the ground in the shared flight); a wait of
        ``takeoff_stall_s`` at a stretch ends the flight."""
        assert self.takeoff_traj is not None
        t = s.t_s - self.phase_t0 - self._takeoff_frozen_s
        ref = self.takeoff_traj(t)
        if 0.0 < t < self.takeoff_path_s and self._lags(s, ref):
            self._takeoff_frozen_s += self._step_s
            self._takeoff_stall_s += self._step_s
            if self._takeoff_stall_s > self.cfg.takeoff_stall_s:
                raise FlightAborted(
                    f"the vehicle did not follow the take-off path: more than "
                    f"{self.cfg.takeoff_lag_m:g} m or {self.cfg.takeoff_lag_rad:g} rad behind "
                    f"it for {self.cfg.takeoff_stall_s:g} s (|e_pos| "
                    f"{math.dist(s.pos_enu_m, ref.pos_enu_m):.2f} m)")
            t = s.t_s - self.phase_t0 - self._takeoff_frozen_s
            r = self.takeoff_traj(t)
            ref = Reference(r.pos_enu_m, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), r.yaw_rad)
        else:
            self._takeoff_stall_s = 0.0
        return t, ref

    def _lags(self, s: VehicleState, ref: Reference) -> bool:
        return (math.dist(s.pos_enu_m, ref.pos_enu_m) > self.cfg.takeoff_lag_m
                or abs(math.remainder(ref.yaw_rad - s.euler_rad[2], math.tau))
                > self.cfg.takeoff_lag_rad)

    def _log_internals(self, s: VehicleState, t_ref: float, ref: Reference, cmd: Command,
                       status: ControlStatus, sp: Setpoint) -> None:
        row = (t_ref, *s.pos_enu_m, *s.vel_enu_m_s, *s.euler_rad, *s.rates_flu_rad_s,
               *ref.pos_enu_m, ref.yaw_rad, status.attitude_ref_rad[0],
               status.attitude_ref_rad[1], cmd.thrust_n, *cmd.torque_flu_nm,
               1.0 if sp.clipped else 0.0, *status.sigma, *status.error, *status.error_rate,
               *status.u_eq, *status.u_sw)
        values = dict(zip(self.recorder.columns, row, strict=True))
        values["phase"] = PHASES.get(self.phase, PHASE_BEFORE_TAKEOFF)
        self.port.log_only(link.smc_array(int(s.t_s * 1e6), values))
        if self.phase == "scenario":
            self.recorder.append(row)
            e = math.dist(s.pos_enu_m, ref.pos_enu_m)
            self._last_error = e
            truth = self.truth.at(s.t_s, 1.5 * self.period)
            if truth is not None:
                truth = truth._replace(pos_enu_m=_minus(truth.pos_enu_m, self.truth_anchor))
                self.truth_recorder.append((t_ref, *truth.pos_enu_m, *truth.vel_enu_m_s,
                                            *truth.euler_rad, *truth.rates_flu_rad_s, *row[13:]))
                if self._telemetry_is_truth and not matches_truth(s, truth):
                    self._telemetry_is_truth = False

    # ------------------------------------------------------------------ phases
    def _in_companion_mode(self) -> bool:
        return fm.is_offboard(self.autopilot, self.custom_mode)

    def _mode_first(self) -> bool:
        """Switch to OFFBOARD / GUIDED before arming, and arm in it: PX4 1.14+ arms in OFFBOARD
        once setpoints stream (and never without RC in POSCTL), ArduCopter arms in GUIDED.
        PX4 <= 1.13 (and the built-in SITL, which reports 1.13) arms first, as before."""
        if self.autopilot != fm.MAV_AUTOPILOT_PX4:
            return True
        v = self.autopilot_version
        return v is None or (v.major, v.minor) > PX4_LAST_ACTUATOR

    def _sequence(self, s: VehicleState) -> None:
        """The next of arm / mode switch, or the flight once armed in the companion mode."""
        armed, mode = self.armed, self._in_companion_mode()
        if armed and mode:
            first = ("nav_takeoff" if needs_nav_takeoff(self.autopilot, self.output,
                                                        self.cfg.takeoff, self._armed_at_start)
                     else "takeoff")
            self._enter(first if self.cfg.takeoff else "scenario", s)
        elif self._mode_first():
            self._enter("mode" if not mode else "arm", s)
        else:
            self._enter("arm" if not armed else "mode", s)

    def _advance_phase(self, s: VehicleState) -> VehicleState:
        """Phase transitions, evaluated at each control step on the autopilot's clock; the
        state in the scenario's frame (it changes when the take-off point is taken)."""
        if self.phase == "prestream":
            if self.hold_ref is None:
                self.phase_t0 = s.t_s
            if s.t_s - self.phase_t0 >= self.cfg.prestream_s and not self.commands.busy():
                self._sequence(s)
        elif self.phase == "arm":
            if self.armed:
                self._sequence(s)
            elif not self.commands.busy():
                self._arm_refused(s)
        elif self.phase == "mode":
            if self._in_companion_mode():
                self._sequence(s)
        elif self.phase == "nav_takeoff":
            self._nav_takeoff_progress(s)
        elif self.phase in ("takeoff", "scenario"):
            if not self._in_companion_mode():
                raise FlightAborted(f"the autopilot left "
                                    f"{'OFFBOARD' if self.autopilot == 12 else 'GUIDED'} "
                                    f"(now {fm.mode_name(self.autopilot, self.custom_mode)})")
            if self.phase == "takeoff" and (s.t_s - self.phase_t0 - self._takeoff_frozen_s
                                            >= self.takeoff_end):
                self._enter("scenario", s)
        elif self.phase == "landing":
            if not self.armed or not self.cfg.land:
                self.phase = "done"
            elif s.t_s - self.phase_t0 > self.cfg.land_timeout_s:
                # a normal disarm: PX4 refuses it until its land detector says landed (and then
                # disarms by itself, COM_DISARM_LAND); never forced in the air
                self.commands.submit(link.MAV_CMD_COMPONENT_ARM_DISARM, (0.0,), optional=True)
                self._warn(f"still armed {self.cfg.land_timeout_s:g} s after LAND: asked for "
                           "a normal disarm (refused while not landed)")
                self.phase = "done"
        if self.phase in ("nav_takeoff", "takeoff") and not self.anchored:
            return self._anchor_at(s)
        return s

    def _nav_takeoff_progress(self, s: VehicleState) -> None:
        """ArduCopter's NAV_TAKEOFF climb (``s`` in the scenario's frame): once at the
        altitude, the take-off path (position targets) to the scenario's start; out of GUIDED,
        or not there within ``nav_takeoff_timeout_s``, the flight ends."""
        nav = self.nav_takeoff
        assert nav is not None
        if not self._in_companion_mode():
            raise FlightAborted("the autopilot left GUIDED during its NAV_TAKEOFF climb (now "
                                f"{fm.mode_name(self.autopilot, self.custom_mode)})")
        height, climb = s.pos_enu_m[2], s.vel_enu_m_s[2]
        if nav.reached(height, climb) and not self.commands.busy():
            self._log_text(f"SMC: NAV_TAKEOFF climb done at {height:.3f} m")
            self._enter("takeoff", s)
            self._make_takeoff(s)
            return
        why = nav.failure(s.t_s, height, climb)
        if why is not None:
            raise FlightAborted(why)

    def _arm_refused(self, s: VehicleState) -> None:
        """The arm command was refused or not answered: ask again every second while the
        estimate may still be settling (ArduPilot's pre-arm checks after the EKF origin),
        until ``ekf_timeout_s`` from the start; then give up with the refusal."""
        now = self.clock()
        if self._arm_retry_at is None:
            self._arm_retry_at = now + 1.0
            return
        if now < self._arm_retry_at:
            return
        result = self.commands.result_of(link.MAV_CMD_COMPONENT_ARM_DISARM)
        why = ("no COMMAND_ACK" if result is None else link.mav_result_name(result))
        if self._last_statustext:
            why += f" ({self._last_statustext})"
        if now - self.commands.created > max(self.cfg.ekf_timeout_s,
                                             self.cfg.prestream_s + 10.0):
            raise FlightAborted(f"arming refused: {why}")
        if not self._arm_noted:
            self._arm_noted = True
            self._say(f"arming refused ({why}); asking again every second up to "
                      f"{self.cfg.ekf_timeout_s:g} s after the start")
        self._arm_retry_at = None
        self.commands.submit(link.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,), optional=True)

    def _anchor_at(self, s: VehicleState) -> VehicleState:
        """Take the vehicle's position on the ground, armed, as the scenario's origin (the
        take-off point; PX4's and ArduPilot's local origin is where the estimator started,
        in SIH 1-2 m off the ground); the take-off path starts from it."""
        if not self._armed_at_start:
            self.anchor = s.pos_enu_m
        elif self.home is not None:  # in the air already: home is where it took off
            self.anchor = frames.ned_to_enu(self.home[1])
        # the truth relative to the same physical point: a constant offset between the
        # simulator's truth and the estimate's frame (home's altitude, the z origin) cancels
        truth = self.truth.at(s.t_s, 1.5 * self.period)
        self.truth_anchor = (truth.pos_enu_m if truth is not None and not self._armed_at_start
                             else self.anchor)
        self.anchored = True
        s = self._in_scenario_frame(s)
        if self.ctrl is not None:  # what it did on the ground, disarmed or spooling, is gone
            self.ctrl.reset()
        self.rate_limiter.reset()
        self._make_takeoff(s)
        x, y, z = self.anchor
        self._log_text(f"SMC: take-off point (local ENU) {x:.3f} {y:.3f} {z:.3f} m")
        return s

    def _make_takeoff(self, s: VehicleState) -> None:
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

    def _enter(self, phase: str, s: VehicleState) -> None:
        self.phase = phase
        self.phase_t0 = s.t_s
        if phase == "arm":
            self._arm_retry_at = None
            self.commands.submit(link.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,), optional=True)
        elif phase == "mode":
            self._set_mode("offboard")
        elif phase == "nav_takeoff":
            alt = takeoff_altitude_m(self.initial_pos[2], self.cfg.takeoff_climb_m)
            self.nav_takeoff = NavTakeoff(alt, s.t_s, self.cfg.nav_takeoff_timeout_s)
            self.commands.submit(MAV_CMD_NAV_TAKEOFF, takeoff_params(alt))
            self.last_setpoint = lockstep_tick(self.port.packer, s.t_s)  # no target now
            self._say(f"MAV_CMD_NAV_TAKEOFF to {alt:g} m above the take-off point (ArduCopter "
                      "flies GUIDED position targets only once airborne)")
        elif phase == "scenario":
            if not self.cfg.takeoff and self.ctrl is not None:  # spawned at the initial
                self.ctrl.reset()  # state: start as smc-sim does
                self.differentiator.reset()
            self._log_text(f"{START_PREFIX} scenario={self.cfg.scenario.name} "
                           f"controller={self.cfg.controller} output={self.output} "
                           f"rate_hz={self.cfg.rate_hz:g}")
        elif phase == "landing":
            end = self.traj(self.cfg.scenario.duration_s)
            self.hold_ref = Reference(end.pos_enu_m, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                                      end.yaw_rad)
            self._set_mode("land" if self.cfg.land else "hold")

    def _log_text(self, text: str) -> None:
        """A STATUSTEXT into the log only; MAVLink 2 chunks when longer than 50 bytes."""
        for msg in link.statustext_chunks(self.port.packer, link.MAV_SEVERITY_INFO, text):
            self.port.log_only(msg)

    def _set_mode(self, which: str, wait: bool = True) -> None:
        if self.autopilot == fm.MAV_AUTOPILOT_ARDUPILOTMEGA:
            number = {"offboard": "GUIDED", "land": "LAND", "hold": "BRAKE"}[which]
            params: tuple[float, ...] = (float(fm.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED),
                                         float(fm.ARDUCOPTER[number]))
        else:
            main, sub = {"offboard": (fm.PX4Main.OFFBOARD, fm.PX4AutoSub.NONE),
                         "land": (fm.PX4Main.AUTO, fm.PX4AutoSub.LAND),
                         "hold": (fm.PX4Main.AUTO, fm.PX4AutoSub.LOITER)}[which]
            params = (float(fm.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(main), float(sub))
        if wait:
            self.commands.submit(link.MAV_CMD_DO_SET_MODE, params)
        else:
            self.commands.send_once(link.MAV_CMD_DO_SET_MODE, params)

    # ------------------------------------------------------------------ reporting
    def _stats(self) -> dict[str, Any]:
        st = self.tracker.stats
        return {"messages_received": st.total, "messages_lost": st.lost,
                "loss_fraction": st.loss_fraction, "telemetry_rejected": st.rejected}

    def _scenario_time(self) -> float:
        """Scenario clock at the last control step (0 before the scenario, its duration
        after it)."""
        if self.scenario_done:
            return self.cfg.scenario.duration_s
        if self.phase == "scenario" and self.last_step_t is not None:
            return self.last_step_t - self.phase_t0
        return 0.0

    def status_text(self) -> str:
        """``t_flight``: autopilot time since the first control step; ``t_scenario``: the
        scenario clock, out of its duration (``-`` before the scored phase)."""
        t_flight = (0.0 if self.first_step_t is None or self.last_step_t is None
                    else self.last_step_t - self.first_step_t)
        scored = self.phase == "scenario" or self.scenario_done
        t_sc = f"{self._scenario_time():6.2f}" if scored else f"{'-':>6}"
        return (f"t_flight={t_flight:7.2f} s  t_scenario={t_sc}/"
                f"{self.cfg.scenario.duration_s:g} s  "
                f"{fm.mode_name(self.autopilot, self.custom_mode):<12} "
                f"{'armed' if self.armed else 'disarmed':<8} {self.phase:<9} "
                f"|e_pos|={self._last_error:.3f} m")

    def _status(self, now: float) -> None:
        if self.status_line is None:
            return
        changed = self.phase != self._status_phase
        if not changed and now < self._next_status:
            return
        self._next_status = now + 0.5
        self._status_phase = self.phase
        self.status_line(self.status_text(), changed)


__all__ = ["FlightAborted", "FlightConfig", "FlightResult", "MavlinkPort",
           "OffboardFlight"]
