"""The ``px4_cascade`` controller: PX4's position -> attitude -> rate loops as a law of smc-sim,
the same classes as the SITL's inner loops (pinned against ``smc_sitl.flight.FlightControl``)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from smc_sitl.autopilot import AutoSub, MainMode
from smc_sitl.config import load_sitl
from smc_sitl.flight import FlightControl
from smc_sitl.setpoints import PositionSetpoint

from smc_offboard.analysis.metrics import compute_metrics, tracking_errors
from smc_offboard.control import make_controller
from smc_offboard.control.px4_cascade import PX4Cascade
from smc_offboard.core import params
from smc_offboard.core.types import Command, Reference, VehicleState
from smc_offboard.model.dynamics import (
    PlantConstants,
    PlantInput,
    derivatives,
    from_vehicle_state,
    to_vehicle_state,
)
from smc_offboard.model.integrator import rk4_step
from smc_offboard.sim.loop import simulate
from smc_offboard.sim.trajectories import make_trajectory

DT = 0.004  # 250 Hz, as simulate(..., decimation=4) at ts = 1 ms
ZERO = (0.0, 0.0, 0.0)


@pytest.fixture(scope="module")
def px4_gains() -> params.PX4CascadeGains:
    return params.load_gains("px4_cascade")


def hover_state(pos=(0.0, 0.0, 2.0), yaw=0.0) -> VehicleState:
    return VehicleState(0.0, pos, ZERO, (0.0, 0.0, yaw), ZERO)


def test_made_by_name_onboard_and_its_gains_file_loads(px4_gains, vehicle, position_loop):
    """GIVEN the shipped gains file WHEN the controller is made by name THEN it is a PX4Cascade
    that runs onboard, with the SITL's MC_* / MPC_* values."""
    c = make_controller("px4_cascade", px4_gains, vehicle, position_loop)
    assert isinstance(c, PX4Cascade) and c.name == "px4_cascade" and c.onboard is True
    assert isinstance(px4_gains, params.PX4CascadeGains)
    assert px4_gains == load_sitl().cascade


@pytest.mark.parametrize("yaw", [0.0, 0.3, -2.5])
def test_hover_at_reference_gives_weight_and_no_torque(px4_gains, vehicle, yaw):
    """GIVEN the vehicle level, at rest, on the reference point and heading WHEN updated
    THEN the thrust is m g and the torques are ~0, the errors are ~0 and all is finite."""
    c = PX4Cascade(px4_gains, vehicle)
    s = hover_state(yaw=yaw)
    cmd, st = c.update(0.0, s, Reference(s.pos_enu_m, ZERO, ZERO, yaw), DT)
    weight = vehicle.mass_kg * vehicle.gravity_m_s2
    assert cmd.thrust_n == pytest.approx(weight, rel=1e-9)
    assert cmd.torque_flu_nm == pytest.approx(ZERO, abs=1e-9)
    assert st.error == pytest.approx((0.0,) * 4, abs=1e-9)
    assert st.attitude_ref_rad == pytest.approx((0.0, 0.0, yaw), abs=1e-9)
    assert st.sigma == st.u_eq == st.u_sw == (0.0,) * 4
    assert all(map(math.isfinite, (*st.error_rate, *st.body_rate_des_flu_rad_s)))


@pytest.mark.parametrize(("yaw", "axis"), [(0.0, 1), (math.pi / 2, 0)])
def test_position_error_east_tilts_the_vehicle_east(px4_gains, vehicle, yaw, axis):
    """GIVEN hovering 1 m west of the reference, heading ``yaw`` (0: nose east, pi/2: nose
    north) WHEN updated THEN the torque is about the one body axis that tilts thrust east
    (FLU: +tau_y, pitch, at yaw 0; +tau_x, roll, at yaw pi/2), and the plant driven by that
    command for 0.3 s accelerates east (x' > 0) and not north."""
    c = PX4Cascade(px4_gains, vehicle)
    s = hover_state(yaw=yaw)
    cmd, st = c.update(0.0, s, Reference((1.0, 0.0, 2.0), ZERO, ZERO, yaw), DT)
    tau = cmd.torque_flu_nm
    assert tau[axis] > 1e-4 and abs(tau[1 - axis]) < 1e-9 * abs(tau[axis])
    assert abs(tau[2]) < 1e-9
    # the attitude setpoint leans east: thrust direction R e_z has a positive x (east) part
    phi_sp, theta_sp, psi_sp = st.attitude_ref_rad
    east = (math.cos(phi_sp) * math.sin(theta_sp) * math.cos(psi_sp)
            + math.sin(phi_sp) * math.sin(psi_sp))
    assert east > 0.0
    # the plant (eqs 14-25) with the command held: angular acceleration of that sign, then x' > 0
    consts = PlantConstants.of(vehicle)
    u = PlantInput(cmd.thrust_n, *tau)
    x = list(from_vehicle_state(s))
    assert derivatives(x, u, consts)[6 + axis] > 0.0  # P' or Q' > 0
    for k in range(300):
        x = rk4_step(lambda t, xs: derivatives(xs, u, consts), k * 1e-3, x, 1e-3)
    v = to_vehicle_state(0.3, x).vel_enu_m_s
    assert v[0] > 0.01 and abs(v[1]) < 1e-6 * abs(v[0]) + 1e-12


def test_reset_restores_the_first_command(px4_gains, vehicle):
    """GIVEN a cascade whose integrators have run WHEN reset THEN the same input gives the
    command of a fresh one (no hidden state survives reset)."""
    c = PX4Cascade(px4_gains, vehicle)
    s = hover_state()
    r = Reference((0.5, -0.3, 2.4), (0.1, 0.0, 0.0), ZERO, 0.2)
    first = c.update(0.0, s, r, DT)[0]
    for k in range(50):
        c.update(k * DT, s, r, DT)
    assert c.update(0.0, s, r, DT)[0] != first
    c.reset()
    assert c.update(0.0, s, r, DT)[0] == first


def test_same_command_as_the_sitl_inner_loops(px4_gains, vehicle):
    """GIVEN the SITL's FlightControl in OFFBOARD with a position setpoint stream and a
    PX4Cascade fed the same reference WHEN both see the same (moving) states for 200 steps
    THEN they give the identical command every step: one implementation, not a copy."""
    cfg = load_sitl()
    fc = FlightControl(cfg, vehicle)
    c = PX4Cascade(cfg.cascade, vehicle)
    traj = make_trajectory(params.load_scenario("s1").trajectory)
    off = (MainMode.OFFBOARD, AutoSub.NONE)
    for k in range(200):
        t = k * DT
        # a state wandering around the reference, so that every term (P, I, D, tilt) acts
        s = VehicleState(t, (0.3 * math.sin(t), -0.2, 1.0 + 0.5 * t),
                         (0.1, 0.2 * math.cos(3 * t), 0.3),
                         (0.05 * math.sin(5 * t), -0.04, 0.1 * t), (0.2, -0.1, 0.05 * math.cos(t)))
        r = traj(t)
        sp = PositionSetpoint(r.pos_enu_m, r.vel_enu_m_s, r.acc_enu_m_s2, r.yaw_rad,
                              r.yaw_rate_rad_s)
        expected = fc.update(off, True, s, sp, DT, landed=False)
        got, status = c.update(t, s, r, DT)
        assert got == expected, k
        assert status.body_rate_des_flu_rad_s == fc.target.rates_flu_rad_s
    assert isinstance(expected, Command)


def test_flies_s1_with_motors_at_250_hz(px4_gains, vehicle, position_loop):
    """GIVEN scenario s1 (helix, vehicle 1 m below it at rest), the motor actuator and the
    cascade at 250 Hz WHEN the loop runs the 20 s THEN it stays bounded and tracks: RMSE below
    the bounds, the 1 m z offset gone within the climb limits, tilt small.

    Measured (this repo, shipped gains): RMSE x 0.021, y 0.063, z 0.174 m, psi 1e-4 rad; max
    |e_z| after 10 s 1.2 mm, max |e_xy| after 10 s 0.03 m (the P position loop lags a 0.5 m/s
    helix); z settles (1 cm) at 5.3 s; tilt < 4.2 deg. The bounds give ~1.5x margin, far below
    what a wrong sign or a broken loop gives (e ~ 1 m or divergence)."""
    h = simulate(params.load_scenario("s1"), "px4_cascade", px4_gains, vehicle, position_loop,
                 actuator="motors", decimation=4).history
    m = compute_metrics(h, "s1", "px4_cascade")
    assert m["rmse"]["x"] < 0.04 and m["rmse"]["y"] < 0.1 and m["rmse"]["z"] < 0.25
    assert m["rmse"]["psi"] < 1e-3
    assert m["settle_s"]["z"] is not None and m["settle_s"]["z"] < 8.0
    e = tracking_errors(h)
    late = h["t_s"] > 10.0
    assert np.max(np.abs(e["z"][late])) < 0.01
    assert np.max(np.hypot(e["x"][late], e["y"][late])) < 0.06
    tilt = np.degrees(np.arccos(np.cos(h["phi"]) * np.cos(h["theta"])))
    assert np.max(tilt) < 10.0
    assert m["saturated_fraction"] == 0.0


def test_hover_step_settles(px4_gains, vehicle, position_loop):
    """GIVEN a hover point with the vehicle 1 m west, 1 m north and 0.5 m below it, at rest,
    heading 0.3 rad off WHEN the loop runs 15 s THEN every output settles (1 cm / 0.01 rad) and
    stays: measured x 7.1 s, y 7.2 s, z 3.9 s, psi 0.9 s, overshoot 0.14 m in x (velocity-loop
    integral), final errors < 2 mm."""
    sc = params.Scenario("hover_step", "", 15.0, 0.001,
                         params.HoverTrajectory("hover", (0.0, 0.0, 2.0), 0.3),
                         params.InitialState(pos_offset_enu_m=(-1.0, 1.0, -0.5)))
    h = simulate(sc, "px4_cascade", px4_gains, vehicle, position_loop, actuator="motors",
                 decimation=4).history
    m = compute_metrics(h, "hover_step", "px4_cascade")
    for k, limit in {"x": 10.0, "y": 10.0, "z": 6.0, "psi": 2.0}.items():
        assert m["settle_s"][k] is not None and m["settle_s"][k] < limit, k
    e = tracking_errors(h)
    assert np.max(e["x"]) < 0.25 and np.min(e["y"]) > -0.25  # overshoot past the point


def test_gains_schema_carries_the_px4_parameter_names():
    """GIVEN the gains schema WHEN its fields are read THEN each carries the PX4 name and the
    writable flag the SITL parameter table is built from."""
    meta = {f.name: f.metadata for f in dataclasses.fields(params.AttitudeGains)}
    assert meta["roll_p"]["param"] == "MC_ROLL_P" and meta["roll_p"]["writable"] is True
    meta = {f.name: f.metadata for f in dataclasses.fields(params.PositionGains)}
    assert meta["tilt_max_deg"]["param"] == "MPC_TILTMAX_AIR"
    assert meta["tilt_max_deg"]["unit"] == "deg"


def test_the_velocity_d_term_is_low_passed_at_mpc_veld_lp(px4_gains, vehicle):
    """GIVEN MPC_XY_VEL_D_ACC = 0.2 and MPC_VELD_LP = 5 Hz WHEN one velocity sample jumps by
    0.1 m/s at dt = 2 ms THEN the D term moves the x acceleration by kd a dv / dt with
    a = 1 - exp(-2 pi 5 dt) (PX4 filters the derivative), not by kd dv / dt."""
    from smc_offboard.autopilots.px4_cascade import PositionControl

    g = px4_gains.position
    assert g.vel_deriv_lp_hz == 5.0 and g.xy_vel_d > 0.0
    pc = PositionControl(dataclasses.replace(g, xy_vel_p=0.0, xy_vel_i=0.0), vehicle)
    q = (1.0, 0.0, 0.0, 0.0)
    nan3 = (math.nan,) * 3
    args = ((0.0, 0.0, 5.0), q, (0.0, 0.0, 5.0), nan3, nan3, 0.0, 0.002, False)
    base = pc.update((0.0, 0.0, 5.0), (0.0, 0.0, 0.0), *args[1:])
    jump = pc.update((0.0, 0.0, 5.0), (0.1, 0.0, 0.0), *args[1:])
    a = 1.0 - math.exp(-2.0 * math.pi * 5.0 * 0.002)
    expected = -g.xy_vel_d * a * 0.1 / 0.002
    assert base.acc_sp_enu_m_s2[0] == pytest.approx(0.0, abs=1e-12)
    assert jump.acc_sp_enu_m_s2[0] == pytest.approx(expected, rel=1e-9)
    assert abs(expected) < 0.1 * g.xy_vel_d * 0.1 / 0.002
