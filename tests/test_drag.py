"""Airframe drag and rotational damping of the plant (vehicle schema), against closed forms.

GIVEN a level vehicle held at hover thrust (so the vertical balance is exact) and no torque,
a body-axis velocity decays as the drag law's ODE says: linear ``m u' = -k u`` gives
``u0 exp(-k t / m)``, quadratic ``m u' = -q |u| u`` gives ``u0 / (1 + q u0 t / m)``; a body rate
under damping ``I P' = -k_w P`` decays as ``P0 exp(-k_w t / I)``. Expected values are the
closed forms, never a run of the code under test.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from smc_offboard.conditions import Conditions, World
from smc_offboard.conditions.schema import WindConditions
from smc_offboard.core import params
from smc_offboard.model.dynamics import PlantConstants, PlantInput, derivatives
from smc_offboard.model.integrator import rk4_step


def _fly(v: params.VehicleParams, x0: tuple[float, ...], t_end: float, h: float = 1e-3):
    c = PlantConstants.of(v)
    u = PlantInput(v.mass_kg * v.gravity_m_s2, 0.0, 0.0, 0.0, 0.0)
    x = x0
    for k in range(int(round(t_end / h))):
        x = rk4_step(lambda t, s: derivatives(s, u, c), k * h, x, h)
    return x


@pytest.fixture
def sih() -> params.VehicleParams:
    return params.load_vehicle(vehicle="px4-sihsim-quadx")


def test_the_paper_vehicle_and_every_old_file_have_no_drag(vehicle):
    """Optional keys, zero when absent: the Pelican of params/vehicle.yaml carries none."""
    assert vehicle.drag_linear_n_s_m == (0.0, 0.0, 0.0)
    assert vehicle.drag_quadratic_n_s2_m2 == (0.0, 0.0, 0.0)
    assert vehicle.damping_nm_s_rad == (0.0, 0.0, 0.0)


def test_px4_sih_vehicle_carries_sih_kdv_and_kdw(sih):
    """SIH_KDV 1.0 N/(m/s) and SIH_KDW 0.025 N m/(rad/s), isotropic (sih_params.c)."""
    assert sih.drag_linear_n_s_m == (1.0, 1.0, 1.0)
    assert sih.damping_nm_s_rad == (0.025, 0.025, 0.025)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_linear_drag_decays_body_velocity_exponentially(sih, axis):
    """m u' = -k u with k = 1 N s/m, m = 1 kg: u(1 s) = u0 / e; position m u0 (1 - 1/e) / k."""
    x0 = [0.0] * 12
    x0[3 + axis] = 2.0
    x = _fly(sih, tuple(x0), 1.0)
    assert x[3 + axis] == pytest.approx(2.0 * math.exp(-1.0), rel=1e-6)
    assert x[axis] == pytest.approx(2.0 * (1.0 - math.exp(-1.0)), rel=1e-6)


def test_quadratic_drag_decays_as_one_over_one_plus_q_u0_t(vehicle):
    """m u' = -q |u| u: u(t) = u0 / (1 + q u0 t / m), for u0 of either sign."""
    v = dataclasses.replace(vehicle, drag_quadratic_n_s2_m2=(0.3, 0.0, 0.0))
    for u0 in (3.0, -3.0):
        x = _fly(v, (0, 0, 0, u0, 0, 0, 0, 0, 0, 0, 0, 0), 2.0)
        assert x[3] == pytest.approx(u0 / (1.0 + 0.3 * abs(u0) * 2.0 / v.mass_kg), rel=1e-6)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_rotational_damping_decays_a_body_rate_exponentially(sih, axis):
    """I P' = -k_w P (one rate alone: the Euler coupling terms vanish): P(t) = P0 e^{-k_w t/I}."""
    x0 = [0.0] * 12
    x0[6 + axis] = 0.5
    inertia = (sih.ixx_kg_m2, sih.iyy_kg_m2, sih.izz_kg_m2)[axis]
    x = _fly(sih, tuple(x0), 0.5)
    assert x[6 + axis] == pytest.approx(0.5 * math.exp(-0.025 * 0.5 / inertia), rel=1e-6)


def test_drag_acts_on_the_air_relative_velocity_in_wind(sih):
    """GIVEN 4 m/s of wind towards the east and SIH's k = 1 N s/m on 1 kg, no rotor drag:
    a vehicle at rest facing east is pushed downwind at k w / m = 4 m/s^2 (body x), and one
    moving with the wind at 4 m/s feels nothing (plant term plus the world's correction)."""
    w = World(Conditions("w", wind=WindConditions((4.0, 0.0, 0.0))), sih, 0.001)
    c = PlantConstants.of(sih)
    u = PlantInput(sih.mass_kg * sih.gravity_m_s2, 0.0, 0.0, 0.0)
    for vel, expected in ((0.0, 4.0), (4.0, 0.0), (6.0, -2.0)):
        x = (0, 0, 1, vel, 0, 0, 0, 0, 0, 0, 0, 0)
        w.begin_step(0.0, x, u)
        assert w.extra is not None
        assert derivatives(x, u, c)[3] + w.extra[3] == pytest.approx(expected, abs=1e-12)


def test_a_negative_drag_names_the_file_and_the_key(tmp_path):
    text = (params.PARAMS_DIR / "vehicles" / "px4-sihsim-quadx.yaml").read_text()
    bad = tmp_path / "v.yaml"
    bad.write_text(text + "drag_linear_n_s_m: [1.0, -1.0, 1.0]\n")
    with pytest.raises(params.ParamError, match=r"v\.yaml.*drag_linear_n_s_m"):
        params.load(bad, params.VehicleParams)


def test_drag_in_the_batch_engine_equals_the_scalar_plant(sih):
    """The batch engine's plant is the same function on arrays: one sample with drag and one
    without give the scalar derivatives of each, bit for bit."""
    vs = [sih, dataclasses.replace(sih, drag_linear_n_s_m=(0.0, 0.0, 0.0),
                                   damping_nm_s_rad=(0.0, 0.0, 0.0))]
    cs = [PlantConstants.of(v) for v in vs]
    cols = PlantConstants(*(np.array(col) for col in zip(*cs)))
    x = (0.1, 0.2, 1.0, 1.5, -0.7, 0.3, 0.2, -0.1, 0.05, 0.1, -0.05, 0.3)
    u = PlantInput(9.0, 0.01, -0.02, 0.003)
    xs = [np.array([a, a]) for a in x]
    out = derivatives(xs, u, cols, None, np.sin, np.cos)
    for k in range(2):
        assert_allclose([o[k] for o in out], derivatives(x, u, cs[k]), rtol=0, atol=0)
