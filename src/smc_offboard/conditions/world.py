"""The conditions of one run, built once: the real vehicle against the controller's model, the
wind, the battery, the estimate and the two link directions, each with its own seeded random
stream (so a run is reproducible from (seed, condition) and one source does not shift another).

The plant side (:class:`World`) is applied where the real vehicle meets it: the plant's
parameters, extra forces and torques on the right-hand sides of (17)-(22) (rotor drag in the
wind, the airframe's drag made air-relative, thrust acting off the centre of gravity) and the
battery's scale on what the rotors give.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from smc_offboard.conditions.delay import DelayLine
from smc_offboard.conditions.estimate import EstimateModel
from smc_offboard.conditions.schema import Conditions
from smc_offboard.conditions.wind import Wind
from smc_offboard.core.params import VehicleParams
from smc_offboard.core.params_check import ParamError
from smc_offboard.core.types import Vec3
from smc_offboard.model.dynamics import PlantInput, State, axis_drag, rotation

#: One random stream per source: (seed, SOURCE) seeds numpy's generator.
SOURCES = {"estimate": 1, "telemetry": 2, "setpoints": 3, "wind": 4}


def stream(seed: int, source: str) -> np.random.Generator:
    return np.random.default_rng([seed, SOURCES[source]])


def real_vehicle(nominal: VehicleParams, c: Conditions, source: str = "") -> VehicleParams:
    """The plant's vehicle: the controller's model with the condition's mismatch applied."""
    m, mo = c.mismatch, c.motors
    ix, iy, iz = m.inertia_fraction
    changes: dict[str, Any] = {
        "mass_kg": nominal.mass_kg * (1.0 + m.mass_fraction),
        "ixx_kg_m2": nominal.ixx_kg_m2 * (1.0 + ix),
        "iyy_kg_m2": nominal.iyy_kg_m2 * (1.0 + iy),
        "izz_kg_m2": nominal.izz_kg_m2 * (1.0 + iz),
        "thrust_coeff_n_s2": nominal.thrust_coeff_n_s2 * (1.0 + mo.thrust_coeff_error),
        "drag_coeff_nm_s2": nominal.drag_coeff_nm_s2 * (1.0 + mo.drag_coeff_error),
    }
    for k, v in changes.items():
        if not v > 0.0:
            raise ParamError(f"{source or c.name}: the mismatch makes {k} = {v:g}: impossible")
    if mo.time_constant_s > 0.0:
        changes["motor_time_constant_s"] = mo.time_constant_s
    return dataclasses.replace(nominal, **changes)


class WorldConstants(NamedTuple):
    """What :func:`world_terms` takes of a :class:`World`."""

    battery: bool
    scale0: float
    drop_per_s: float
    windy: bool
    k_drag: float
    airframe_drag: bool
    lin_drag: Vec3
    quad_drag: Vec3
    mass_kg: float
    cog: Vec3
    inv_i: tuple[float, float]


def thrust_scale(w: WorldConstants, t: float) -> float:
    """The battery's scale on what the rotors give at t."""
    return max(0.05, w.scale0 - w.drop_per_s * t)


def _drag_to_air(w: WorldConstants, axis: int, v: float, wind: float) -> float:
    """What turns the plant's airframe drag on the ground velocity ``v`` (eqs 17-19 of
    :mod:`smc_offboard.model.dynamics`) into drag on the air-relative ``v - wind``."""
    lin, quad = w.lin_drag[axis], w.quad_drag[axis]
    return (axis_drag(lin, quad, v - wind) - axis_drag(lin, quad, v)) / w.mass_kg


def world_terms(w: WorldConstants, t: float, x: Any, u: PlantInput, wind: Vec3) -> tuple[
        PlantInput, tuple[float, ...], bool]:
    """The input the rotors really give over the step at t from state x (battery), the terms
    added to (17)-(22) for it (rotor and airframe drag in the wind ``wind``, thrust off the
    centre of gravity), and whether there are such terms."""
    if w.battery:
        k = thrust_scale(w, t)
        u = PlantInput(u.thrust_n * k, u.torque_x_nm * k, u.torque_y_nm * k,
                       u.torque_z_nm * k, u.rotor_speed_sum_rad_s * math.sqrt(k))
    e3 = e4 = e5 = e6 = e7 = 0.0
    if w.windy:
        r = rotation(x[9], x[10], x[11])  # body -> world rows; R^T w is the body wind
        wb0 = r[0][0] * wind[0] + r[1][0] * wind[1] + r[2][0] * wind[2]
        wb1 = r[0][1] * wind[0] + r[1][1] * wind[1] + r[2][1] * wind[2]
        wb2 = r[0][2] * wind[0] + r[1][2] * wind[1] + r[2][2] * wind[2]
        e3 = -w.k_drag * (x[3] - wb0)  # (17)
        e4 = -w.k_drag * (x[4] - wb1)  # (18)
        if w.airframe_drag:
            e3 += _drag_to_air(w, 0, x[3], wb0)
            e4 += _drag_to_air(w, 1, x[4], wb1)
            e5 += _drag_to_air(w, 2, x[5], wb2)
    rx, ry = w.cog[0], w.cog[1]
    off = rx != 0.0 or ry != 0.0
    if off:  # thrust applied at -r from the centre of gravity: tau = (-r) x (0, 0, T)
        e6 = -ry * u.thrust_n * w.inv_i[0]  # (20)
        e7 = rx * u.thrust_n * w.inv_i[1]  # (21)
    return u, (0.0, 0.0, 0.0, e3, e4, e5, e6, e7, 0.0, 0.0, 0.0, 0.0), w.windy or off


class World:
    """The plant-side conditions; :meth:`begin_step` once per plant step, at its start."""

    def __init__(self, c: Conditions, plant: VehicleParams, dt_s: float) -> None:
        self.c = c
        self.plant = plant
        self.wind = Wind(c.wind, dt_s, stream(c.seed, "wind"))
        self.k_drag = c.wind.rotor_drag_1_s
        self.windy = self.k_drag > 0.0 and (any(c.wind.mean_enu_m_s)
                                            or self.wind.gusts is not None)
        self.lin_drag, self.quad_drag = plant.drag_linear_n_s_m, plant.drag_quadratic_n_s2_m2
        self.airframe_drag = any(self.lin_drag) or any(self.quad_drag)
        self.windy = self.windy or (self.airframe_drag and (any(c.wind.mean_enu_m_s)
                                                            or self.wind.gusts is not None))
        self.cog = c.mismatch.cog_offset_flu_m
        self.inv_i = (1.0 / plant.ixx_kg_m2, 1.0 / plant.iyy_kg_m2)
        b = c.battery
        self.scale0, self.drop_per_s = b.thrust_scale_start, b.thrust_scale_drop_per_min / 60.0
        self.battery = self.scale0 != 1.0 or self.drop_per_s > 0.0
        self.extra: tuple[float, ...] | None = None
        self._k = self.constants

    @property
    def active(self) -> bool:
        return self.windy or any(self.cog) or self.battery

    @property
    def constants(self) -> WorldConstants:
        return WorldConstants(self.battery, self.scale0, self.drop_per_s, self.windy, self.k_drag,
                              self.airframe_drag, self.lin_drag, self.quad_drag,
                              self.plant.mass_kg, self.cog, self.inv_i)

    def thrust_scale(self, t: float) -> float:
        return thrust_scale(self._k, t)

    def begin_step(self, t: float, x: State, u: PlantInput) -> PlantInput:
        """The input the rotors really give over this step (battery), and :attr:`extra`, the
        terms added to (17)-(22) for it (held over the step): :func:`world_terms`."""
        wind = self.wind.step() if self.windy else self.wind.enu_m_s
        u, extra, has = world_terms(self._k, t, x, u, wind)
        self.extra = extra if has else None
        return u


@dataclass
class Realisation:
    """Everything stochastic of one run under ``conditions`` (seeded)."""

    conditions: Conditions
    world: World
    estimate: EstimateModel
    telemetry: DelayLine  # type: ignore[type-arg]
    setpoints: DelayLine  # type: ignore[type-arg]

    @classmethod
    def build(cls, c: Conditions, nominal_plant: VehicleParams, dt_s: float,
              source: str = "") -> Realisation:
        plant = real_vehicle(nominal_plant, c, source)
        return cls(c, World(c, plant, dt_s), EstimateModel(c.estimate, stream(c.seed, "estimate")),
                   DelayLine.telemetry(c.link, stream(c.seed, "telemetry")),
                   DelayLine.setpoints(c.link, stream(c.seed, "setpoints")))
