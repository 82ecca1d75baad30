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
from typing import Any

import numpy as np

from smc_offboard.conditions.delay import DelayLine
from smc_offboard.conditions.estimate import EstimateModel
from smc_offboard.conditions.schema import Conditions
from smc_offboard.conditions.wind import Wind
from smc_offboard.core.params import VehicleParams
from smc_offboard.core.params_check import ParamError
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

    def _drag_to_air(self, axis: int, v: float, wind: float) -> float:
        """What turns the plant's airframe drag on the ground velocity ``v`` (eqs 17-19 of
        :mod:`smc_offboard.model.dynamics`) into drag on the air-relative ``v - wind``."""
        lin, quad = self.lin_drag[axis], self.quad_drag[axis]
        return (axis_drag(lin, quad, v - wind) - axis_drag(lin, quad, v)) / self.plant.mass_kg

    @property
    def active(self) -> bool:
        return self.windy or any(self.cog) or self.battery

    def thrust_scale(self, t: float) -> float:
        return max(0.05, self.scale0 - self.drop_per_s * t)

    def begin_step(self, t: float, x: State, u: PlantInput) -> PlantInput:
        """The input the rotors really give over this step (battery), and :attr:`extra`, the
        terms added to (17)-(22) for it (held over the step)."""
        if self.battery:
            k = self.thrust_scale(t)
            u = PlantInput(u.thrust_n * k, u.torque_x_nm * k, u.torque_y_nm * k,
                           u.torque_z_nm * k, u.rotor_speed_sum_rad_s * math.sqrt(k))
        extra = [0.0] * 12
        if self.windy:
            w = self.wind.step()
            r = rotation(x[9], x[10], x[11])  # body -> world rows; R^T w is the body wind
            wb0 = r[0][0] * w[0] + r[1][0] * w[1] + r[2][0] * w[2]
            wb1 = r[0][1] * w[0] + r[1][1] * w[1] + r[2][1] * w[2]
            wb2 = r[0][2] * w[0] + r[1][2] * w[1] + r[2][2] * w[2]
            extra[3] = -self.k_drag * (x[3] - wb0)  # (17)
            extra[4] = -self.k_drag * (x[4] - wb1)  # (18)
            if self.airframe_drag:
                for i, wb in ((3, wb0), (4, wb1), (5, wb2)):
                    extra[i] += self._drag_to_air(i - 3, x[i], wb)
        rx, ry, _ = self.cog
        if rx or ry:  # thrust applied at -r from the centre of gravity: tau = (-r) x (0, 0, T)
            extra[6] = -ry * u.thrust_n * self.inv_i[0]  # (20)
            extra[7] = rx * u.thrust_n * self.inv_i[1]  # (21)
        self.extra = tuple(extra) if (self.windy or rx or ry) else None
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
