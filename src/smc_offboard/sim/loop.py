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
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from smc_offboard.conditions import IDEAL, Conditions, Realisation
from smc_offboard.control import SlidingModeController, make_controller
from smc_offboard.core.history import COLUMNS, Recorder
from smc_offboard.core.params import (
    ParamError,
    PositionLoopParams,
    Scenario,
    VehicleParams,
    plant_params,
)
from smc_offboard.core.types import Command, ControlStatus, Reference, VehicleState
from smc_offboard.model.actuators import Actuator, make_actuator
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


def _simulate_compiled(scenario: Scenario, ctrl: SlidingModeController, act: Actuator,
                       controller: str, x0: State, n: int, h: float, decimation: int,
                       measured: bool, traj: Callable[[float], Reference],
                       dist: Callable[[float], tuple[float, ...] | None],
                       disturbed: tuple[int, ...], consts: PlantConstants,
                       progress: Callable[[float], None] | None, started: float,
                       real: Realisation, conditions: Conditions) -> SimResult:
    """:func:`simulate`'s loop by :func:`smc_offboard.sim.compiled.run`, its result alike."""
    period = h * decimation
    out = sim_compiled.run(x0, n, h, decimation, measured, traj, dist, disturbed, consts,
                           ctrl.law_for(period), act, progress)
    columns = (*COLUMNS, "thrust_applied_n")
    history = {c: out.rows[:, i].copy() for i, c in enumerate(columns)}
    k = len(out.rows)
    if out.result == sim_compiled.BAD_COMMAND:
        raise SimulationDiverged(f"{controller}: non-finite command at t = {k * h:.3f} s", k,
                                 history)
    if out.result == sim_compiled.BAD_STATE:
        raise SimulationDiverged(f"{controller}: the plant state became non-finite at "
                                 f"t = {(k - 1) * h:.3f} s", k, history)
    controls = n // decimation + 1  # each counted as sent, as the transparent loop does
    real.telemetry.sent += controls
    real.setpoints.sent += controls
    wall = time.perf_counter() - started
    return SimResult(history, wall, scenario.name, controller, act.name, 1.0 / period,
                     "measured" if measured else "rebuilt", conditions.name, conditions.seed,
                     {"telemetry_sent": real.telemetry.sent,
                      "telemetry_lost": real.telemetry.lost,
                      "setpoints_sent": real.setpoints.sent,
                      "setpoints_lost": real.setpoints.lost},
                     real.world.plant.max_thrust_n)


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
    measured = euler_rates == "measured"
    differentiator = EulerRateDifferentiator() if euler_rates == "differentiated" else None
    model_plant = plant_params(vehicle, scenario)
    h = scenario.ts_s
    real = Realisation.build(conditions, model_plant, h)
    world, est, telemetry, setpoints = real.world, real.estimate, real.telemetry, real.setpoints
    consts = PlantConstants.of(world.plant)
    ctrl = make_controller(controller, gains, vehicle, position_loop)
    act = make_actuator(actuator, model_plant, world.plant)
    act.reset((model_plant.hover_omega_sq,) * 4)
    traj = make_trajectory(scenario.trajectory)
    dist = make_disturbance(scenario.disturbances)
    n = int(round(scenario.duration_s / h))
    period = h * decimation
    x = initial_state(scenario)
    rec = Recorder((*COLUMNS, "thrust_applied_n"))
    started = time.perf_counter()
    u: PlantInput | None = None
    extra: tuple[float, ...] | None = None
    applied = Command(vehicle.mass_kg * vehicle.gravity_m_s2, (0.0, 0.0, 0.0))
    cmd, status = applied, ControlStatus((0.0,) * 4, (0.0,) * 4, (0.0,) * 4, (0.0,) * 4,
                                         (0.0,) * 4, (0.0, 0.0, 0.0))
    held_ref = traj(0.0)
    last_sample_t: float | None = None
    report_every = max(1, n // 50)
    # a memoryless actuator gives the same input for the same command: applied once per command
    memoryless = actuator == "ideal" or world.plant.motor_time_constant_s == 0.0
    # no estimate error and instant links: the controller gets the truth and the mixer its
    # command on the same step (what EstimateModel and DelayLine would give), counted as sent
    transparent = (est.lag_s == 0.0 and not est.noisy and telemetry.instant
                   and setpoints.instant)
    world_active = world.active
    acted: tuple[Command, PlantInput] | None = None
    checked: Command | None = None
    if scenario.disturbances:
        # d(t) at the row and the four RK4 stages: three distinct times, each evaluated once
        memo: dict[float, tuple[float, ...] | None] = {}
        evaluate = dist

        def dist(t: float) -> tuple[float, ...] | None:
            v = memo.get(t, memo)
            if v is memo:
                if len(memo) > 8:
                    memo.clear()
                v = memo[t] = evaluate(t)
            return v  # type: ignore[return-value]

    def f(t: float, xs: State) -> State:
        d = dist(t)
        if extra is not None:
            d = extra if d is None else tuple(a + b for a, b in zip(d, extra, strict=True))
        return derivatives(xs, u, consts, d)  # type: ignore[arg-type]

    disturbed = disturbed_states(scenario.disturbances)
    if not world_active:  # no extra terms ever: the disturbance added where it enters

        def f(t: float, xs: State) -> State:
            dx = derivatives(xs, u, consts)  # type: ignore[arg-type]
            if disturbed:
                d = dist(t)
                for i in disturbed:
                    dx[i] = dx[i] + d[i]  # type: ignore[index]
            return dx

    if compiled is not False:
        covered = transparent and not world_active and differentiator is None
        if (covered and isinstance(ctrl, SlidingModeController)
                and sim_compiled.available()):
            try:
                return _simulate_compiled(scenario, ctrl, act, controller, x, n, h,
                                          decimation, measured, traj, dist, disturbed, consts,
                                          progress, started, real, conditions)
            except sim_compiled.NotCompiled as exc:
                if compiled:
                    raise
                warnings.warn(f"{exc}; the Python loop runs instead", RuntimeWarning,
                              stacklevel=2)
        elif compiled:
            raise ValueError(f"{controller} with actuator {actuator}, Euler rates {euler_rates} "
                             f"and conditions {conditions.name!r} has no compiled loop"
                             + ("" if sim_compiled.available() else " (numba is missing)"))
    record = rec.rows.append
    s: VehicleState | None = None

    for k in range(n + 1):
        t = k * h
        ref = traj(t)
        true_rates = None
        if measured:
            true_rates = euler_rates_of((x[9], x[10], x[11]), (x[6], x[7], x[8]))
            d = dist(t)
            if d is not None:
                true_rates = (true_rates[0] + d[9], true_rates[1] + d[10],
                              true_rates[2] + d[11])
        truth = to_vehicle_state(t, x, true_rates)
        control_step = k % decimation == 0
        if transparent:
            if control_step:
                if ctrl.onboard:
                    setpoints.sent += 1  # the offboard side streams the reference
                    cmd, status = ctrl.update(t, truth, ref, period)
                else:
                    telemetry.sent += 1
                    s = truth
                    steps = 1 if last_sample_t is None else max(1, round((t - last_sample_t)
                                                                         / period))
                    last_sample_t = t
                    if differentiator is not None:
                        s = s._replace(euler_rates_rad_s=differentiator.update(t, s.euler_rad))
                    cmd, status = ctrl.update(t, s, ref, period * steps)
                    setpoints.sent += 1
                applied = cmd
        elif ctrl.onboard:
            est.push(truth)
            if control_step:
                setpoints.send(t, ref)  # the offboard side streams the reference
                held_ref = setpoints.receive(t) or held_ref
                cmd, status = ctrl.update(t, est.estimate(t), held_ref, period)
                applied = cmd
        else:
            est.push(truth)
            if control_step:
                telemetry.send(t, est.estimate(t))
            s = telemetry.receive(t)
            if s is not None:
                steps = 1 if last_sample_t is None else max(1, round((s.t_s - last_sample_t)
                                                                     / period))
                last_sample_t = s.t_s
                if differentiator is not None:
                    s = s._replace(euler_rates_rad_s=differentiator.update(s.t_s, s.euler_rad))
                cmd, status = ctrl.update(s.t_s, s, ref if s.t_s == t else traj(s.t_s),
                                          period * steps)
                setpoints.send(t, cmd)
            applied = setpoints.receive(t) or applied
        if cmd is not checked:
            if not all(map(math.isfinite, (cmd.thrust_n, *cmd.torque_flu_nm))):
                raise SimulationDiverged(f"{controller}: non-finite command at t = {t:.3f} s",
                                         k, rec.arrays())
            checked = cmd
        if acted is None or acted[0] is not applied or not memoryless:
            acted = (applied, act.apply(applied, h))
        u = world.begin_step(t, x, acted[1]) if world_active else acted[1]
        extra = world.extra
        record((t, *truth.pos_enu_m, *truth.vel_enu_m_s, *truth.euler_rad,
                *truth.rates_flu_rad_s, *ref.pos_enu_m, ref.yaw_rad,
                status.attitude_ref_rad[0], status.attitude_ref_rad[1], cmd.thrust_n,
                *cmd.torque_flu_nm, 1.0 if act.saturated else 0.0, *status.sigma,
                *status.error, *status.error_rate, *status.u_eq, *status.u_sw, u.thrust_n))
        if k == n:
            break
        try:
            x = rk4_step(f, t, x, h)
        except (ValueError, OverflowError) as exc:  # math.sin(inf) of an RK4 stage's state
            raise SimulationDiverged(f"{controller}: the plant state became non-finite at "
                                     f"t = {t:.3f} s ({exc})", k + 1, rec.arrays()) from exc
        if not math.isfinite(sum(x)) and not all(map(math.isfinite, x)):  # sum: the quick test
            raise SimulationDiverged(f"{controller}: the plant state became non-finite at "
                                     f"t = {t:.3f} s", k + 1, rec.arrays())
        if progress is not None and k % report_every == 0:
            progress(k / n)
    wall = time.perf_counter() - started
    if progress is not None:
        progress(1.0)
    return SimResult(rec.arrays(), wall, scenario.name, controller, actuator,
                     1.0 / period, euler_rates, conditions.name, conditions.seed,
                     {"telemetry_sent": telemetry.sent, "telemetry_lost": telemetry.lost,
                      "setpoints_sent": setpoints.sent, "setpoints_lost": setpoints.lost},
                     world.plant.max_thrust_n)
