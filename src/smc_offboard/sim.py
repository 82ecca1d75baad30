"""In-process closed loop: trajectory -> controller -> actuator -> plant (RK4), no MAVLink.

The control is evaluated once per step of ``scenario.ts_s`` (or every ``decimation`` steps)
and held over it; the plant integrates with RK4 at ``ts_s``; disturbances are evaluated at the
RK4 stage times.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from smc_offboard.control import make_controller
from smc_offboard.disturbances import make_disturbance
from smc_offboard.estimation import EulerRateDifferentiator
from smc_offboard.history import Recorder
from smc_offboard.model.actuators import make_actuator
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
from smc_offboard.params import (
    PositionLoopParams,
    Scenario,
    VehicleParams,
    plant_params,
)
from smc_offboard.trajectories import make_trajectory
from smc_offboard.types import VehicleState


class SimulationDiverged(RuntimeError):
    """The closed loop produced a non-finite command."""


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


def initial_state(scenario: Scenario) -> State:
    """The scenario's initial plant state (ENU/FLU), relative to the reference at t = 0."""
    ref = make_trajectory(scenario.trajectory)(0.0)
    ini = scenario.initial
    pos = tuple(a + b for a, b in zip(ref.pos_enu_m, ini.pos_offset_enu_m, strict=True))
    vel = ref.vel_enu_m_s if ini.at_reference_velocity else (0.0, 0.0, 0.0)
    return from_vehicle_state(VehicleState(0.0, pos, vel, ini.euler_rad,  # type: ignore[arg-type]
                                           ini.rates_flu_rad_s))


def simulate(scenario: Scenario, controller: str, gains: object, vehicle: VehicleParams,
             position_loop: PositionLoopParams, actuator: str = "ideal", decimation: int = 1,
             progress: Callable[[float], None] | None = None,
             euler_rates: str = "measured") -> SimResult:
    """Run ``controller`` on ``scenario``; the controller uses ``vehicle``, the plant the
    scenario's ``plant:`` overrides of it.

    ``euler_rates``: ``measured`` gives the controller the plant's true (phi', theta', psi'),
    disturbance included; ``differentiated`` a backward difference of the attitude at the
    control rate (what the offboard process can do with MAVLink attitude); ``rebuilt`` lets the
    controller compute W omega from the body rates. They differ only when a disturbance enters
    (23)-(25).
    """
    if euler_rates not in EULER_RATE_SOURCES:
        raise ValueError(f"euler_rates must be one of {EULER_RATE_SOURCES}")
    measured = euler_rates == "measured"
    differentiator = EulerRateDifferentiator() if euler_rates == "differentiated" else None
    plant = plant_params(vehicle, scenario)
    consts = PlantConstants.of(plant)
    ctrl = make_controller(controller, gains, vehicle, position_loop)  # type: ignore[arg-type]
    act = make_actuator(actuator, plant)
    act.reset((plant.hover_omega_sq,) * 4)
    traj = make_trajectory(scenario.trajectory)
    dist = make_disturbance(scenario.disturbances)
    h = scenario.ts_s
    n = int(round(scenario.duration_s / h))
    x = initial_state(scenario)
    rec = Recorder()
    started = time.perf_counter()
    u: PlantInput | None = None
    cmd = status = None
    report_every = max(1, n // 50)

    def f(t: float, xs: State) -> State:
        return derivatives(xs, u, consts, dist(t))  # type: ignore[arg-type]

    for k in range(n + 1):
        t = k * h
        rates = None
        if measured:
            rates = euler_rates_of((x[9], x[10], x[11]), (x[6], x[7], x[8]))
            d = dist(t)
            if d is not None:
                rates = (rates[0] + d[9], rates[1] + d[10], rates[2] + d[11])
        control_step = k % decimation == 0
        if differentiator is not None and control_step:
            rates = differentiator.update(t, (x[9], x[10], x[11]))
        s = to_vehicle_state(t, x, rates)
        ref = traj(t)
        if control_step:
            cmd, status = ctrl.update(t, s, ref, h * decimation)
            if not all(map(math.isfinite, (cmd.thrust_n, *cmd.torque_flu_nm))):
                raise SimulationDiverged(f"{controller}: non-finite command at t = {t:.3f} s "
                                         f"(state {s})")
        assert cmd is not None and status is not None  # k = 0 is a control step
        u = act.apply(cmd, h)
        rec.append((t, *s.pos_enu_m, *s.vel_enu_m_s, *s.euler_rad, *s.rates_flu_rad_s,
                    *ref.pos_enu_m, ref.yaw_rad, status.attitude_ref_rad[0],
                    status.attitude_ref_rad[1], cmd.thrust_n, *cmd.torque_flu_nm,
                    1.0 if act.saturated else 0.0, *status.sigma, *status.error,
                    *status.error_rate, *status.u_eq, *status.u_sw))
        if k == n:
            break
        x = rk4_step(f, t, x, h)
        if progress is not None and k % report_every == 0:
            progress(k / n)
    wall = time.perf_counter() - started
    if progress is not None:
        progress(1.0)
    return SimResult(rec.arrays(), wall, scenario.name, controller, actuator,
                     1.0 / (h * decimation), euler_rates)
