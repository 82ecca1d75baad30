"""Group-0 actuator normalisation shared by the SITL and the offboard side."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from smc_offboard.autopilots.normalisation import FullScale, denormalise, normalise
from smc_offboard.core.types import Command
from smc_offboard.model import allocation


@pytest.fixture(scope="module")
def fs(vehicle):
    return FullScale.of(vehicle)


def test_full_scale_from_l_b_d_omega_max(vehicle, fs):
    w2 = vehicle.omega_max_rad_s**2
    assert fs.thrust_n == pytest.approx(4 * vehicle.thrust_coeff_n_s2 * w2)  # ~49.2 N
    assert fs.thrust_n == pytest.approx(49.2, abs=0.1)
    assert fs.torque_xy_nm == pytest.approx(vehicle.arm_length_m * vehicle.thrust_coeff_n_s2 * w2)
    assert fs.torque_z_nm == pytest.approx(2 * vehicle.drag_coeff_nm_s2 * w2)


def test_signs_follow_frd(fs):
    # positive FLU roll torque = positive FRD roll; positive FLU pitch / yaw = negative FRD
    r, p, y, t = normalise(Command(10.0, (0.1, 0.1, 0.01)), fs)
    assert r > 0 and p < 0 and y < 0 and t == pytest.approx(10.0 / fs.thrust_n)


def test_hover_throttle(vehicle, fs):
    hover = vehicle.mass_kg * vehicle.gravity_m_s2
    assert normalise(Command(hover, (0, 0, 0)), fs)[3] == pytest.approx(0.263, abs=1e-3)


def test_clipped(fs):
    assert normalise(Command(1e3, (1e3, -1e3, 1e3)), fs) == (1.0, 1.0, -1.0, 1.0)
    assert normalise(Command(-5.0, (0, 0, 0)), fs)[3] == 0.0
    assert denormalise((2.0, 0.0, 0.0, -1.0), fs) == denormalise((1.0, 0.0, 0.0, 0.0), fs)


unit = st.floats(-1.0, 1.0)


@given(unit, unit, unit, st.floats(0.0, 1.0))
def test_round_trip(fs, r, p, y, t):
    assert normalise(denormalise((r, p, y, t), fs), fs) == pytest.approx((r, p, y, t), abs=1e-12)


def test_full_scale_roll_is_exactly_feasible_at_half_throttle(vehicle, fs):
    # GIVEN full roll at half throttle  THEN rotor 1 at Omega_max, rotor 3 stopped
    cmd = denormalise((1.0, 0.0, 0.0, 0.5), fs)
    tx, ty, tz = cmd.torque_flu_nm
    w = allocation.inverse((cmd.thrust_n, tx, ty, tz), vehicle)
    top = vehicle.omega_max_rad_s**2
    assert w[0] == pytest.approx(top) and w[2] == pytest.approx(0.0, abs=1e-6 * top)
