"""The simulated vehicle: the paper's plant f (``smc_offboard.model``), the motor actuator, ground
contact and the scenario's disturbances, stepped by RK4 at the SITL's plant rate.

Ground contact: the ground is z = 0 (ENU). A step that ends below it puts the vehicle back on it
at rest, level, keeping its yaw; the vehicle is ``on_ground`` while that keeps happening (thrust
below weight). Disturbances run on the plant's own scenario clock, which starts when the vehicle
is released (:meth:`Plant.release`); before that none act.

A *pinned* plant (``--spawn scenario``) holds its initial state with the motors at hover until
released: the vehicle hangs in a test stand while the offboard side pre-streams setpoints.

Conditions (:class:`smc_offboard.conditions.World`, as ``smc-sim`` applies them): the physics
are the real vehicle's (``world.plant``: mass, inertia, motor coefficients and lag), the mixer
allocates with the model the autopilot is configured with; each step ``world.begin_step``
scales what the rotors give (battery) and sets ``world.extra`` (rotor drag in the wind, thrust
off the centre of gravity), added to the derivatives while the vehicle is off the ground (on
it, the ground holds it). The battery runs on the plant's time since boot.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from smc_offboard.conditions import World
from smc_offboard.core.params import VehicleParams
from smc_offboard.core.types import Command, Vec3, Vec4, VehicleState
from smc_offboard.model.actuators import MotorActuator
from smc_offboard.model.dynamics import (
    PlantConstants,
    PlantInput,
    State,
    derivatives,
    to_vehicle_state,
)
from smc_offboard.model.integrator import rk4_step
from smc_offboard.sim.disturbances import DisturbanceFn


class Plant:
    """12-state quadrotor + motors + ground, one :meth:`step` per plant period ``dt_s``."""

    def __init__(self, vehicle: VehicleParams, disturbance: DisturbanceFn, dt_s: float,
                 x0: State, *, airborne: bool = False, world: World | None = None) -> None:
        real = vehicle if world is None else world.plant
        self.model = vehicle
        self.vehicle = real
        self.dt_s = dt_s
        self.t_s = 0.0  # since boot (the battery's clock)
        self._c = PlantConstants.of(real)
        self._dist = disturbance
        self._world = world if world is not None and world.active else None
        self._act = MotorActuator(vehicle, real)
        self.x: State = tuple(x0)
        self.pinned = airborne
        self.on_ground = not airborne
        self.scenario_t_s: float | None = None
        self.input = PlantInput(0.0, 0.0, 0.0, 0.0)
        self.specific_force_flu: Vec3 = (0.0, 0.0, vehicle.gravity_m_s2)
        self._act.reset((vehicle.hover_omega_sq,) * 4 if airborne else (0.0,) * 4)
        if airborne:
            self.input = PlantInput(vehicle.mass_kg * vehicle.gravity_m_s2, 0.0, 0.0, 0.0)

    @property
    def omega_sq(self) -> Vec4:
        return self._act.omega_sq

    def release(self) -> None:
        """Unpin, and start the scenario (disturbance) clock, once."""
        self.pinned = False
        if self.scenario_t_s is None:
            self.scenario_t_s = 0.0

    def state(self, t_s: float) -> VehicleState:
        return to_vehicle_state(t_s, self.x)

    def step(self, cmd: Command) -> None:
        """Hold ``cmd`` over one period and integrate."""
        t_boot = self.t_s
        self.t_s = t_boot + self.dt_s
        if self.pinned:
            return
        u = self._act.apply(cmd, self.dt_s)
        extra: Sequence[float] | None = None
        world = self._world
        if world is not None:
            u = world.begin_step(t_boot, self.x, u)
            extra = None if self.on_ground else world.extra
        self.input = u
        t0 = self.scenario_t_s
        c = self._c
        dist = self._dist
        if t0 is None:
            def f(t: float, x: Sequence[float]) -> State:
                return derivatives(x, u, c, extra)
        elif extra is None:
            def f(t: float, x: Sequence[float]) -> State:
                return derivatives(x, u, c, dist(t))
        else:
            def f(t: float, x: Sequence[float]) -> State:
                d = dist(t)
                return derivatives(x, u, c, extra if d is None else [
                    a + b for a, b in zip(d, extra, strict=True)])
        x: State = rk4_step(f, t0 or 0.0, self.x, self.dt_s)
        if t0 is not None:
            self.scenario_t_s = t0 + self.dt_s
        if x[2] < 0.0:
            x = (x[0], x[1], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, x[11])
            self.on_ground = True
            self.specific_force_flu = (0.0, 0.0, c.g)
        else:
            self.on_ground = False
            self.specific_force_flu = (0.0, 0.0, u.thrust_n * c.inv_mass)
        if not math.isfinite(sum(x)):
            raise FloatingPointError(f"plant state not finite: {x}")
        self.x = x
