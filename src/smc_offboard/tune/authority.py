"""Which Monte Carlo draws a vehicle can hold at all, whatever its gains: the draws the robust
objective of ``smc-sim tune`` is scored on (:mod:`.draws`).

Holding station in an air stream of speed V needs a horizontal specific force (the plant's
drag, eqs (17)-(19) of :mod:`smc_offboard.model.dynamics`, and the conditions' rotor drag)

    a_req(V) = k_rotor V + max_i (k_lin,i V + k_quad,i V^2) / m,   i = body x, y

(the worst body axis, the air stream along it), and the position loop can tilt the thrust by at
most theta_max, which gives at most (T cos theta = m g)

    a_max = g tan(theta_max).

The air speed a draw asks the vehicle to hold is its steady wind plus ``GUST_SIGMAS`` times the
Dryden longitudinal intensity at the draw's altitude and W20 (MIL-F-8785C,
:func:`smc_offboard.conditions.dryden_low_altitude`): V = |w_xy| + GUST_SIGMAS sigma_u. At field's
altitude the gust's correlation time L_u / V is several seconds, so a flight of 20-40 s sees
about ten of them and its largest gust is about 2 sigma (sigma sqrt(2 ln 10)), held for seconds:
the vehicle must hold that, not ride it out. (With 1 sigma, the held-out draws of
``ardupilot-quad`` that stayed within 10 m but drifted 1-4 m, with the hand and the tuned gains
alike, were all of W20 18-22 m/s.) A draw is within authority if a_req(V) <= a_max for the
plant it flies (the drawn mass, the conditions' mismatch). Only the vehicle file, the position
loop's tilt limit and the draw decide it, never the gains, so the before and the after gains are
scored on the same draws. The trajectory's own speed and acceleration are not counted (they are
the scenario's, the same for every draw).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from smc_offboard.batch import SimSetup
from smc_offboard.conditions import Conditions, dryden_low_altitude, real_vehicle
from smc_offboard.core.params import VehicleParams, plant_params

#: Gust margin: the Dryden longitudinal sigmas added to the steady wind (the flight's peak gust).
GUST_SIGMAS = 2.0


def air_speed_m_s(c: Conditions) -> float:
    """V = |w_xy| + GUST_SIGMAS sigma_u (module docstring)."""
    w = c.wind.mean_enu_m_s
    t = c.wind.turbulence
    sigma_u = (dryden_low_altitude(t.altitude_m, t.w20_m_s)[0][0]
               if t.model == "dryden" else 0.0)
    return math.hypot(w[0], w[1]) + GUST_SIGMAS * sigma_u


def required_m_s2(plant: VehicleParams, c: Conditions, v_m_s: float) -> float:
    """a_req(V): horizontal specific force to hold against an air stream of ``v_m_s``."""
    airframe = max((lin * v_m_s + quad * v_m_s**2) / plant.mass_kg for lin, quad in zip(
        plant.drag_linear_n_s_m[:2], plant.drag_quadratic_n_s2_m2[:2], strict=True))
    return c.wind.rotor_drag_1_s * v_m_s + airframe


@dataclass(frozen=True)
class Authority:
    """A draw's demand against the vehicle's horizontal authority (m/s^2)."""

    required_m_s2: float
    available_m_s2: float

    @property
    def within(self) -> bool:
        return self.required_m_s2 <= self.available_m_s2


def authority(s: SimSetup) -> Authority:
    """The flight's a_req(V) against a_max = g tan(theta_max), for the plant it flies."""
    plant = real_vehicle(plant_params(s.vehicle, s.scenario), s.conditions)
    return Authority(required_m_s2(plant, s.conditions, air_speed_m_s(s.conditions)),
                     plant.gravity_m_s2 * math.tan(s.position_loop.max_tilt_rad))
