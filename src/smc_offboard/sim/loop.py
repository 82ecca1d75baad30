"""In-process closed loop: trajectory -> controller -> actuator -> plant (RK4), no MAVLink.

The control is evaluated once per step of ``scenario.ts_s`` (or every ``decimation`` steps)
and held over it; the plant integrates with RK4 at ``ts_s``; disturbances are evaluated at the
RK4 stage times. Where numba is installed and the setting allows, the same loop runs compiled
(:mod:`smc_offboard.sim.compiled`), with the same history bit for bit.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from smc_offboard.conditions import IDEAL, Conditions, Realisation
from smc_offboard.conditions.delay import periods_between
from smc_offboard.control import Controller, SlidingModeController, make_controller
from smc_offboard.control.px4_cascade import PX4Cascade
from smc_offboard.control.sosmc_hw import HardwareSOSMC
from smc_offboard.core.history import COLUMNS, Recorder
from smc_offboard.core.params import PositionLoopParams, Scenario, VehicleParams, plant_params
from smc_offboard.core.params_check import ParamError
from smc_offboard.core.types import Command, ControlStatus, Reference, VehicleState
from smc_offboard.model.actuators import Actuator, IdealActuator, MotorActuator, make_actuator
from smc_offboard.model.dynamics import (
    PlantConstants,
    PlantInput,
    State,
    derivatives,
    from_vehicle_state,
    to_vehicle_state,
)
from smc_offboard.model.dynamics import euler_rates as euler_rates_of
from smc_offboard.model.integrator import rk4_step
from smc_offboard.sim import compiled as sim_compiled
from smc_offboard.sim import compiled_hw as sim_compiled_hw
from smc_offboard.sim.disturbances import disturbed_states, make_disturbance
from smc_offboard.sim.estimation import EulerRateDifferentiator
from smc_offboard.sim.trajectories import make_trajectory


class SimulationDiverged(RuntimeError):
    """The closed loop produced a non-finite command or state; ``steps`` plant steps were taken
    and ``history`` holds the rows recorded until then."""

    def __init__(self, message: str, steps: int = 0,
                 history: dict[str, np.ndarray] | None = None) -> None:
        super().__init__(message)
        self.steps = steps
        self.history = history if history is not None else {}


EULER_RATE_SOURCES = ("measured", "differentiated", "rebuilt")


@dataclass(frozen=True)
class SimResult:
    history: dict[str, np.ndarray]
    wall_s: float
    scenario: str
    controller: str
    actuator: str
    control_rate_hz: float
    euler_rates: str
    conditions: str = "ideal"
    seed: int = 0
    link: dict[str, int] = field(default_factory=dict)
    thrust_max_n: float = math.inf
    """What the plant's rotors can give at most (4 b Omega_max^2 of the real vehicle)."""


def initial_state(scenario: Scenario) -> State:
    """The scenario's initial plant state (ENU/FLU), relative to the reference at t = 0."""
    ref = make_trajectory(scenario.trajectory)(0.0)
    ini = scenario.initial
    pos = tuple(a + b for a, b in zip(ref.pos_enu_m, ini.pos_offset_enu_m, strict=True))
    vel = ref.vel_enu_m_s if ini.at_reference_velocity else (0.0, 0.0, 0.0)
    return from_vehicle_state(VehicleState(0.0, pos, vel, ini.euler_rad,  # type: ignore[arg-type]
                                           ini.rates_flu_rad_s))


def decimation_for(sc: Scenario, rate_hz: float) -> int:
    """Plant steps per control step; the rate must divide the plant rate 1/Ts."""
    plant_hz = 1.0 / sc.ts_s
    if not (math.isfinite(rate_hz) and 0.0 < rate_hz <= plant_hz):
        raise ParamError(f"control rate {rate_hz:g} Hz: must be in (0, {plant_hz:g}] Hz (the "
                         f"plant rate 1/Ts of scenario {sc.name})")
    dec = plant_hz / rate_hz
    if abs(dec - round(dec)) > 1e-9:
        lo, hi = plant_hz / math.ceil(dec), plant_hz / math.floor(dec)
        raise ParamError(f"control rate {rate_hz:g} Hz: must divide the plant rate "
                         f"{plant_hz:g} Hz (e.g. {lo:g} or {hi:g} Hz)")
    return int(round(dec))


@dataclass
class _Flight:
    """One flight's closed loop, built by :func:`_prepare` for either loop."""

    scenario: Scenario
    controller: str
    actuator: str
    euler_rates: str
    conditions: Conditions
    ctrl: Controller
    act: Actuator
    real: Realisation
    consts: PlantConstants
    traj: Callable[[float], Reference]
    dist: Callable[[float], tuple[float, ...] | None]
    disturbed: tuple[int, ...]
    x0: State
    n: int
    h: float
    decimation: int
    hover: Command
    differentiator: EulerRateDifferentiator | None
    progress: Callable[[float], None] | None
    started: float = 0.0

    @property
    def period(self) -> float:
        """The control period h * decimation (s)."""
        return self.h * self.decimation

    @property
    def measured(self) -> bool:
        return self.euler_rates == "measured"

    @property
    def transparent(self) -> bool:
        """No estimate error and instant links: the controller gets the truth and the mixer
        its command on the same step (what EstimateModel and DelayLine would give)."""
        est, real = self.real.estimate, self.real
        return (est.lag_s == 0.0 and not est.noisy and real.telemetry.instant
                and real.setpoints.instant)

    def link_counts(self) -> dict[str, int]:
        """The messages sent and lost on each link (:attr:`SimResult.link`)."""
        tel, sp = self.real.telemetry, self.real.setpoints
        return {"telemetry_sent": tel.sent, "telemetry_lost": tel.lost,
                "setpoints_sent": sp.sent, "setpoints_lost": sp.lost}


def _memoised(dist: Callable[[float], tuple[float, ...] | None]) -> Callable[
        [float], tuple[float, ...] | None]:
    """``dist`` remembering its last few values: d(t) at the row and the four RK4 stages are
    three distinct times, each evaluated once."""
    memo: dict[float, tuple[float, ...] | None] = {}

    def memo_dist(t: float) -> tuple[float, ...] | None:
        v = memo.get(t, memo)
        if v is memo:
            if len(memo) > 8:
                memo.clear()
            v = memo[t] = dist(t)
        return v  # type: ignore[return-value]
    return memo_dist


def _prepare(scenario: Scenario, controller: str, gains: object, vehicle: VehicleParams,
             position_loop: PositionLoopParams, actuator: str, decimation: int,
             progress: Callable[[float], None] | None, euler_rates: str,
             conditions: Conditions) -> _Flight:
    """The controller, actuator, plant, conditions, trajectory and disturbance of a flight."""
    differentiator = EulerRateDifferentiator() if euler_rates == "differentiated" else None
    model_plant = plant_params(vehicle, scenario)
    h = scenario.ts_s
    real = Realisation.build(conditions, model_plant, h)
    consts = PlantConstants.of(real.world.plant)
    ctrl = make_controller(controller, gains, vehicle, position_loop)
    act = make_actuator(actuator, model_plant, real.world.plant)
    act.reset((model_plant.hover_omega_sq,) * 4)
    traj = make_trajectory(scenario.trajectory)
    dist = make_disturbance(scenario.disturbances)
    return _Flight(scenario, controller, actuator, euler_rates, conditions, ctrl, act, real,
                   consts, traj, _memoised(dist) if scenario.disturbances else dist,
                   disturbed_states(scenario.disturbances), initial_state(scenario),
                   int(round(scenario.duration_s / h)), h, decimation,
                   Command(vehicle.mass_kg * vehicle.gravity_m_s2, (0.0, 0.0, 0.0)),
                   differentiator, progress)


def _result(fl: _Flight, out: sim_compiled.Outcome) -> SimResult:
    """:func:`simulate`'s result of a compiled loop's rows; a divergence raised as the Python
    loop raises it."""
    h = fl.h
    columns = (*COLUMNS, "thrust_applied_n")
    history = {c: out.rows[:, i].copy() for i, c in enumerate(columns)}
    k = len(out.rows)
    if out.result == sim_compiled.BAD_COMMAND:
        raise SimulationDiverged(f"{fl.controller}: non-finite command at t = {k * h:.3f} s", k,
                                 history)
    if out.result == sim_compiled.BAD_STATE:
        raise SimulationDiverged(f"{fl.controller}: the plant state became non-finite at "
                                 f"t = {(k - 1) * h:.3f} s", k, history)
    wall = time.perf_counter() - fl.started
    return SimResult(history, wall, fl.scenario.name, fl.controller, fl.act.name, 1.0 / fl.period,
                     fl.euler_rates, fl.conditions.name, fl.conditions.seed, fl.link_counts(),
                     fl.real.world.plant.max_thrust_n)


def _simulate_compiled(fl: _Flight) -> SimResult:
    """:func:`simulate`'s loop by :func:`smc_offboard.sim.compiled.run`, its result alike."""
    h, n, decimation, real = fl.h, fl.n, fl.decimation, fl.real
    assert isinstance(fl.ctrl, SlidingModeController)
    out = sim_compiled.run(fl.x0, n, h, decimation, fl.measured, fl.scenario, fl.disturbed,
                           fl.consts, fl.ctrl.law_for(fl.period), fl.act, fl.progress)
    if out.result == sim_compiled.DONE:
        controls = n // decimation + 1  # each counted as sent, as the transparent loop does
        real.telemetry.sent += controls
        real.setpoints.sent += controls
    return _result(fl, out)


def _simulate_compiled_hw(fl: _Flight) -> SimResult | None:
    """:func:`simulate`'s loop under conditions by :func:`smc_offboard.sim.compiled_hw.run_hw`;
    None when the flight needs the Python loop (:data:`~.compiled_hw.NEEDS_PYTHON`)."""
    ctrl, act = fl.ctrl, fl.act
    assert isinstance(ctrl, HardwareSOSMC | SlidingModeController | PX4Cascade)
    assert isinstance(act, IdealActuator | MotorActuator)
    out = sim_compiled_hw.run_hw(fl.x0, fl.n, fl.h, fl.decimation, fl.scenario, fl.disturbed,
                                 fl.consts, ctrl, act, fl.real, fl.hover, fl.euler_rates,
                                 fl.progress)
    return None if out.result == sim_compiled_hw.NEEDS_PYTHON else _result(fl, out)


def _compiled_kind(fl: _Flight) -> str:
    """Which compiled loop covers ``fl`` ("paper", "hw"), or "" (the Python loop's turn):
    "paper" (:mod:`.compiled`) the paper's laws under conditions that change only the plant
    with measured or rebuilt Euler rates; "hw" (:mod:`.compiled_hw`) under every condition but
    a replayed estimate ``sosmc_hw`` with any Euler rates (it reads none: its own
    differentiator gives them, H9-H11), ``px4_cascade`` (it reads none) and the paper's laws
    with differentiated or rebuilt ones (measured ones under an estimate or the world: the
    Python loop)."""
    ctrl = fl.ctrl
    if isinstance(ctrl, SlidingModeController):
        if fl.transparent and not fl.real.world.active and fl.differentiator is None:
            return "paper"
        return "hw" if not fl.measured and sim_compiled_hw.covers(fl.real) else ""
    covered = isinstance(ctrl, HardwareSOSMC | PX4Cascade) and sim_compiled_hw.covers(fl.real)
    return "hw" if covered else ""


def _try_compiled(fl: _Flight, compiled: bool | None) -> SimResult | None:
    """The compiled loop's result where it covers ``fl`` (None: the Python loop's turn)."""
    kind = _compiled_kind(fl)
    if kind and sim_compiled.available():
        try:
            if kind == "paper":
                return _simulate_compiled(fl)
            result = _simulate_compiled_hw(fl)
            if result is None and compiled:
                raise ValueError(f"{fl.controller}: a gap of more than "
                                 f"{sim_compiled_hw.PERIODS} control periods between two "
                                 "samples has no compiled loop")
            return result
        except sim_compiled.NotCompiled as exc:
            if compiled:
                raise
            warnings.warn(f"{exc}; the Python loop runs instead", RuntimeWarning,
                          stacklevel=3)
    elif compiled:
        raise ValueError(f"{fl.controller} with actuator {fl.actuator}, Euler rates "
                         f"{fl.euler_rates} and conditions {fl.conditions.name!r} has no "
                         "compiled loop" + ("" if sim_compiled.available()
                                            else " (numba is missing)"))
    return None


def simulate(scenario: Scenario, controller: str, gains: object, vehicle: VehicleParams,
             position_loop: PositionLoopParams, actuator: str = "ideal", decimation: int = 1,
             progress: Callable[[float], None] | None = None,
             euler_rates: str = "measured", conditions: Conditions = IDEAL,
             seed: int | None = None, compiled: bool | None = None) -> SimResult:
    """Run ``controller`` on ``scenario``; the controller uses ``vehicle``, the plant the
    scenario's ``plant:`` overrides of it and the ``conditions``' mismatch.

    ``euler_rates``: ``measured`` gives the controller the plant's true (phi', theta', psi'),
    disturbance included (under noisy conditions: the estimate's, i.e. delayed and noisy);
    ``differentiated`` a backward difference of the attitude at the control rate (what the
    offboard process can do with MAVLink attitude); ``rebuilt`` lets the controller compute
    W omega from the body rates. They differ only when a disturbance enters (23)-(25).

    ``conditions`` (:mod:`smc_offboard.conditions`, seeded by ``seed`` or the file's) sit where
    a real vehicle meets them: the estimate (noise, bias, lag) is sampled at the control rate,
    sent over the telemetry link (latency, jitter, loss); an offboard controller steps on each
    sample that arrives and its command reaches the mixer over the setpoint link; an onboard
    one (``px4_cascade``) runs at the control rate on the estimate and receives the reference
    over the setpoint link. The history (and every metric) holds the plant's true state.

    ``compiled``: run the loop compiled by numba (:mod:`smc_offboard.sim.compiled`: the same
    functions, the same history bit for bit) where it applies; None (default) does so when
    numba is installed (and warns and runs the Python loop if numba cannot compile it), True
    requires it, False keeps the Python loop.
    """
    if euler_rates not in EULER_RATE_SOURCES:
        raise ValueError(f"euler_rates must be one of {EULER_RATE_SOURCES}")
    if seed is not None:
        conditions = dataclasses.replace(conditions, seed=seed)
    fl = _prepare(scenario, controller, gains, vehicle, position_loop, actuator, decimation,
                  progress, euler_rates, conditions)
    fl.started = time.perf_counter()
    if compiled is not False:
        result = _try_compiled(fl, compiled)
        if result is not None:
            return result
        if _compiled_kind(fl) == "hw" and sim_compiled.available():  # draws taken: anew
            fl = _prepare(scenario, controller, gains, vehicle, position_loop, actuator,
                          decimation, progress, euler_rates, conditions)
            fl.started = time.perf_counter()
    return _PythonLoop(fl).run()


class _PythonLoop:
    """:func:`simulate`'s loop in Python, for every setting: per plant step the truth, the
    control (through the estimate and the links unless they are transparent), the actuator,
    the history row and one RK4 step."""

    def __init__(self, fl: _Flight) -> None:
        self.fl = fl
        self.x = fl.x0
        self.rec = Recorder((*COLUMNS, "thrust_applied_n"))
        self.u: PlantInput | None = None
        self.extra: tuple[float, ...] | None = None
        self.applied = self.cmd = fl.hover
        self.status = ControlStatus((0.0,) * 4, (0.0,) * 4, (0.0,) * 4, (0.0,) * 4, (0.0,) * 4,
                                    (0.0, 0.0, 0.0))
        self.held_ref = fl.traj(0.0)
        self.last_sample_t: float | None = None
        self.acted: tuple[Command, PlantInput] | None = None
        self.checked: Command | None = None
        # a memoryless actuator gives the same input for the same command: applied once each
        self.memoryless = (fl.actuator == "ideal"
                           or fl.real.world.plant.motor_time_constant_s == 0.0)
        self.transparent = fl.transparent
        self.world_active = fl.real.world.active

    def run(self) -> SimResult:
        fl = self.fl
        n, h, traj, progress = fl.n, fl.h, fl.traj, fl.progress
        f = self._rhs if self.world_active else self._rhs_plain
        report_every = max(1, n // 50)
        for k in range(n + 1):
            t = k * h
            ref = traj(t)
            truth = self._truth(t)
            control_step = k % fl.decimation == 0
            if self.transparent:
                if control_step:
                    self._control_transparent(t, truth, ref)
            elif fl.ctrl.onboard:
                self._control_onboard(t, truth, ref, control_step)
            else:
                self._control_offboard(t, truth, ref, control_step)
            self._actuate(k, t)
            self._record(t, truth, ref)
            if k == n:
                break
            self._step(f, k, t)
            if progress is not None and k % report_every == 0:
                progress(k / n)
        wall = time.perf_counter() - fl.started
        if progress is not None:
            progress(1.0)
        return SimResult(self.rec.arrays(), wall, fl.scenario.name, fl.controller, fl.actuator,
                         1.0 / fl.period, fl.euler_rates, fl.conditions.name, fl.conditions.seed,
                         fl.link_counts(), fl.real.world.plant.max_thrust_n)

    def _rhs(self, t: float, xs: State) -> Sequence[float]:
        """The plant's derivatives with the disturbance and the world's extra terms."""
        d = self.fl.dist(t)
        extra = self.extra
        if extra is not None:
            d = extra if d is None else tuple(a + b for a, b in zip(d, extra, strict=True))
        return derivatives(xs, self.u, self.fl.consts, d)  # type: ignore[arg-type]

    def _rhs_plain(self, t: float, xs: State) -> Sequence[float]:
        """No extra terms ever: the disturbance added where it enters."""
        dx = derivatives(xs, self.u, self.fl.consts)  # type: ignore[arg-type]
        disturbed = self.fl.disturbed
        if not disturbed:
            return dx
        d = self.fl.dist(t)
        out = list(dx)
        for i in disturbed:
            out[i] = out[i] + d[i]  # type: ignore[index]
        return out

    def _truth(self, t: float) -> VehicleState:
        """The plant's state at t, with its true Euler rates (disturbance included) when the
        controller is given them."""
        x = self.x
        true_rates = None
        if self.fl.measured:
            true_rates = euler_rates_of((x[9], x[10], x[11]), (x[6], x[7], x[8]))
            d = self.fl.dist(t)
            if d is not None:
                true_rates = (true_rates[0] + d[9], true_rates[1] + d[10],
                              true_rates[2] + d[11])
        return to_vehicle_state(t, x, true_rates)

    def _steps_since(self, t: float) -> int:
        """Control periods since the last sample the controller got (1 at the first)."""
        last, self.last_sample_t = self.last_sample_t, t
        return periods_between(last is not None, 0.0 if last is None else last, t,
                               self.fl.period)

    def _control_transparent(self, t: float, truth: VehicleState, ref: Reference) -> None:
        """A control step on the truth, its command applied at once; each message counted
        as sent."""
        fl, setpoints = self.fl, self.fl.real.setpoints
        if fl.ctrl.onboard:
            setpoints.sent += 1  # the offboard side streams the reference
            self.cmd, self.status = fl.ctrl.update(t, truth, ref, fl.period)
        else:
            fl.real.telemetry.sent += 1
            s = truth
            steps = self._steps_since(t)
            if fl.differentiator is not None:
                s = s._replace(euler_rates_rad_s=fl.differentiator.update(t, s.euler_rad))
            self.cmd, self.status = fl.ctrl.update(t, s, ref, fl.period * steps)
            setpoints.sent += 1
        self.applied = self.cmd

    def _control_onboard(self, t: float, truth: VehicleState, ref: Reference,
                         control_step: bool) -> None:
        """An onboard controller on the estimate, the reference over the setpoint link."""
        fl, est, setpoints = self.fl, self.fl.real.estimate, self.fl.real.setpoints
        est.push(truth)
        if control_step:
            setpoints.send(t, ref)  # the offboard side streams the reference
            self.held_ref = setpoints.receive(t) or self.held_ref
            self.cmd, self.status = fl.ctrl.update(t, est.estimate(t), self.held_ref, fl.period)
            self.applied = self.cmd

    def _control_offboard(self, t: float, truth: VehicleState, ref: Reference,
                          control_step: bool) -> None:
        """An offboard controller on each estimate the telemetry link delivers, its command
        over the setpoint link."""
        fl, est, real = self.fl, self.fl.real.estimate, self.fl.real
        est.push(truth)
        if control_step:
            real.telemetry.send(t, est.estimate(t))
        s = real.telemetry.receive(t)
        if s is not None:
            steps = self._steps_since(s.t_s)
            if fl.differentiator is not None:
                s = s._replace(euler_rates_rad_s=fl.differentiator.update(s.t_s, s.euler_rad))
            self.cmd, self.status = fl.ctrl.update(s.t_s, s, ref if s.t_s == t else fl.traj(
                s.t_s), fl.period * steps)
            real.setpoints.send(t, self.cmd)
        self.applied = real.setpoints.receive(t) or self.applied

    def _actuate(self, k: int, t: float) -> None:
        """Check a new command, apply the one held through the actuator and the world."""
        cmd = self.cmd
        if cmd is not self.checked:
            if not all(map(math.isfinite, (cmd.thrust_n, *cmd.torque_flu_nm))):
                raise SimulationDiverged(f"{self.fl.controller}: non-finite command at "
                                         f"t = {t:.3f} s", k, self.rec.arrays())
            self.checked = cmd
        acted, applied = self.acted, self.applied
        if acted is None or acted[0] is not applied or not self.memoryless:
            acted = self.acted = (applied, self.fl.act.apply(applied, self.fl.h))
        world = self.fl.real.world
        self.u = world.begin_step(t, self.x, acted[1]) if self.world_active else acted[1]
        self.extra = world.extra

    def _record(self, t: float, truth: VehicleState, ref: Reference) -> None:
        cmd, status = self.cmd, self.status
        self.rec.rows.append((
            t, *truth.pos_enu_m, *truth.vel_enu_m_s, *truth.euler_rad, *truth.rates_flu_rad_s,
            *ref.pos_enu_m, ref.yaw_rad, status.attitude_ref_rad[0], status.attitude_ref_rad[1],
            cmd.thrust_n, *cmd.torque_flu_nm, 1.0 if self.fl.act.saturated else 0.0,
            *status.sigma, *status.error, *status.error_rate, *status.u_eq, *status.u_sw,
            self.u.thrust_n))  # type: ignore[union-attr]

    def _step(self, f: Callable[[float, State], State], k: int, t: float) -> None:
        """One RK4 step of the plant; a non-finite state ends the flight."""
        name = self.fl.controller
        try:
            self.x = rk4_step(f, t, self.x, self.fl.h)
        except (ValueError, OverflowError) as exc:  # math.sin(inf) of an RK4 stage's state
            raise SimulationDiverged(f"{name}: the plant state became non-finite at "
                                     f"t = {t:.3f} s ({exc})", k + 1, self.rec.arrays()) from exc
        x = self.x
        if not math.isfinite(sum(x)) and not all(map(math.isfinite, x)):  # sum: the quick test
            raise SimulationDiverged(f"{name}: the plant state became non-finite at "
                                     f"t = {t:.3f} s", k + 1, self.rec.arrays())
