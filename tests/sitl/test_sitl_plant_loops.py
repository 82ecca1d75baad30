"""Plant wrapper (ground contact, pinning, disturbance clock) and the PX4-style inner loops,
closed loop with the plant inside the test, no sockets."""

from __future__ import annotations

import math

import pytest
from smc_sitl.autopilot import AutoSub, MainMode
from smc_sitl.config import load_sitl
from smc_sitl.flight import FlightControl
from smc_sitl.plant import Plant
from smc_sitl.setpoints import AttitudeSetpoint, PositionSetpoint

from smc_offboard.autopilots.px4_cascade import (
    AttitudeControl,
    RateControl,
    attitude_from_thrust_dir,
)
from smc_offboard.core import frames
from smc_offboard.core.params import load_scenario
from smc_offboard.core.types import Command
from smc_offboard.sim.disturbances import make_disturbance

DT = 0.001
NAN = math.nan
GROUND = (0.0,) * 12


def plant(vehicle, x0=GROUND, airborne=False, dist=()):
    return Plant(vehicle, make_disturbance(dist), DT, x0, airborne=airborne)


def test_ground_contact_holds_and_releases(vehicle):
    p = plant(vehicle)
    weight = vehicle.mass_kg * vehicle.gravity_m_s2
    # GIVEN on the ground  WHEN thrust below weight (and a torque)  THEN it stays, level
    for _ in range(200):
        p.step(Command(0.8 * weight, (0.01, 0.0, 0.0)))
    assert p.on_ground and p.x[2] == 0.0 and p.x[9] == 0.0
    assert p.specific_force_flu == (0.0, 0.0, vehicle.gravity_m_s2)
    # WHEN thrust above weight  THEN it lifts off
    for _ in range(300):
        p.step(Command(1.2 * weight, (0.0, 0.0, 0.0)))
    assert not p.on_ground and p.x[2] > 0.05
    # WHEN the motors stop  THEN it falls back and cannot go through the ground
    for _ in range(2000):
        p.step(Command(0.0, (0.0, 0.0, 0.0)))
    assert p.on_ground and p.x[2] == 0.0 and p.x[5] == 0.0


def test_pinned_until_released_and_disturbance_clock(vehicle):
    sc = load_scenario("s2")  # d3 = 1 m/s^2 pulse on w' for 0 <= t < 1 s
    x0 = (0.0, 0.0, 1.0) + (0.0,) * 9
    hover = Command(vehicle.mass_kg * vehicle.gravity_m_s2, (0.0, 0.0, 0.0))
    p = plant(vehicle, x0, airborne=True, dist=sc.disturbances)
    assert p.omega_sq[0] == pytest.approx(vehicle.mass_kg * vehicle.gravity_m_s2
                                          / (4 * vehicle.thrust_coeff_n_s2))
    for _ in range(100):
        p.step(Command(0.0, (0.0, 0.0, 0.0)))
    assert p.x == x0  # held
    p.release()
    for _ in range(500):
        p.step(hover)
    # the pulse pushes up from release on: w = 0.5 m/s after 0.5 s
    assert p.x[5] == pytest.approx(0.5, abs=1e-6) and p.scenario_t_s == pytest.approx(0.5)


def test_attitude_p_at_reference_and_sign():
    att = AttitudeControl(load_sitl().attitude)
    q = frames.quat_from_euler((0.1, -0.2, 0.3))
    assert att.update(q, q) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    # a setpoint rolled further right asks for a positive roll rate
    r = att.update(frames.quat_from_euler((0.0, 0.0, 0.0)), frames.quat_from_euler((0.1, 0, 0)))
    assert r[0] > 0 and abs(r[1]) < 1e-12 and abs(r[2]) < 1e-12


def test_rate_control_at_reference_gives_gyroscopic_torque_only(vehicle):
    rc = RateControl(load_sitl().attitude, vehicle)
    w = (0.3, -0.2, 0.1)
    tau = rc.update(w, w, DT, landed=False)
    j = (vehicle.ixx_kg_m2, vehicle.iyy_kg_m2, vehicle.izz_kg_m2)
    jw = (j[0] * w[0], j[1] * w[1], j[2] * w[2])
    cross = (w[1] * jw[2] - w[2] * jw[1], w[2] * jw[0] - w[0] * jw[2], w[0] * jw[1] - w[1] * jw[0])
    assert tau == pytest.approx(cross)


def test_thrust_direction_to_attitude():
    z = (math.sin(0.2), 0.0, math.cos(0.2))  # tilted towards +x (east), heading north
    q = attitude_from_thrust_dir(z, math.pi / 2)
    assert frames.quat_rotate(q, (0.0, 0.0, 1.0)) == pytest.approx(z)
    assert frames.euler_from_quat(q)[2] == pytest.approx(math.pi / 2)


def fly(vehicle, fc, p, mode, sp, seconds):
    dec = 2
    cmd = Command(0.0, (0.0, 0.0, 0.0))
    for k in range(int(seconds / DT)):
        if k % dec == 0:
            cmd = fc.update(mode, True, p.state(k * DT), sp, dec * DT, p.on_ground)
        p.step(cmd)


def test_position_and_attitude_loops_close_on_the_plant(vehicle):
    cfg = load_sitl()
    fc = FlightControl(cfg, vehicle)
    p = plant(vehicle)
    off = (MainMode.OFFBOARD, AutoSub.NONE)
    # GIVEN on the ground  WHEN a position setpoint 2 m up, 1 m east  THEN reached
    sp = PositionSetpoint((1.0, 0.0, 2.0), (NAN,) * 3, (NAN,) * 3, 0.0, NAN)
    fly(vehicle, fc, p, off, sp, 10.0)
    assert p.x[:3] == pytest.approx((1.0, 0.0, 2.0), abs=0.05)
    assert p.x[11] == pytest.approx(0.0, abs=0.02)
    # WHEN an attitude setpoint (ENU roll 0.1) at hover thrust  THEN it holds it
    q = frames.quat_from_euler((0.1, 0.0, 0.0))
    hover = vehicle.mass_kg * vehicle.gravity_m_s2 / vehicle.max_thrust_n
    fly(vehicle, fc, p, off, AttitudeSetpoint(q, (NAN,) * 3, hover / math.cos(0.1)), 1.0)
    assert p.x[9] == pytest.approx(0.1, abs=0.01)


def test_hold_then_land_then_idle(vehicle):
    cfg = load_sitl()
    fc = FlightControl(cfg, vehicle)
    p = plant(vehicle, (0.0, 0.0, 3.0) + (0.0,) * 9, airborne=True)
    p.release()
    fly(vehicle, fc, p, (MainMode.AUTO, AutoSub.LOITER), None, 2.0)
    assert p.x[2] == pytest.approx(3.0, abs=0.05)
    fly(vehicle, fc, p, (MainMode.AUTO, AutoSub.LAND), None, 3.0)
    assert p.x[5] == pytest.approx(-cfg.commander.land_speed_m_s, abs=0.1)  # w ~ z' level
    fly(vehicle, fc, p, (MainMode.AUTO, AutoSub.LAND), None, 3.0)
    assert p.on_ground
