"""ArduCopter's attitude controller (src/smc_offboard/autopilots/ardupilot_atc.py): closed forms
of its pieces and its behaviour with the plant inside the test. Its identification against
ArduCopter's own DataFlash log is ``test_ardupilot_atc_replay.py``.
"""
from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from smc_sitl.plant import Plant

from smc_offboard.autopilots.ardupilot_atc import (
    ArduCopterATC,
    actuator_to_thrust,
    inv_sqrt_controller,
    mix_plus,
    sqrt_controller,
    throttle_boosted,
    thrust_to_actuator,
)
from smc_offboard.core import frames
from smc_offboard.core.params import (
    ArduCopterATCGains,
    VehicleParams,
)
from smc_offboard.core.types import VehicleState
from smc_offboard.model.dynamics import from_vehicle_state

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "logs"))

DT = 0.0025  # SCHED_LOOP_RATE 400 Hz
LEVEL: VehicleState = VehicleState(0.0, (0.0, 0.0, 5.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                                   (0.0, 0.0, 0.0))


def _v3(values: Any) -> tuple[float, float, float]:
    x, y, z = values
    return (float(x), float(y), float(z))


def hover_fraction(v: VehicleParams) -> float:
    return v.mass_kg * v.gravity_m_s2 / v.max_thrust_n


# ------------------------------------------------------------------------ (a) closed forms
def test_sqrt_controller_closed_form() -> None:
    p, a = 4.5, 6.0
    lin = a / p**2
    assert sqrt_controller(0.5 * lin, p, a, 0.0) == pytest.approx(p * 0.5 * lin)
    for e in (2.0 * lin, 0.7, 3.0):
        assert sqrt_controller(e, p, a, 0.0) == pytest.approx(math.sqrt(2 * a * (e - lin / 2)))
        assert sqrt_controller(-e, p, a, 0.0) == pytest.approx(-math.sqrt(2 * a * (e - lin / 2)))
    assert sqrt_controller(lin * (1 + 1e-9), p, a, 0.0) == pytest.approx(p * lin)  # continuous
    assert sqrt_controller(0.3, 0.0, a, 0.0) == pytest.approx(math.sqrt(2 * a * 0.3))
    assert sqrt_controller(0.3, p, 0.0, 0.0) == pytest.approx(p * 0.3)
    assert sqrt_controller(0.01, 1000.0, 0.0, DT) == pytest.approx(0.01 / DT)  # last-step clamp
    assert sqrt_controller(0.0, p, a, DT) == 0.0
    for out in (0.1, 1.0, 5.0, -3.0):
        assert sqrt_controller(inv_sqrt_controller(out, p, a), p, a, 0.0) == pytest.approx(out)


def test_thrust_curve_inverts_the_rotor_curve(gains: ArduCopterATCGains) -> None:
    e, lo, hi = gains.mot_thst_expo, gains.mot_spin_min, gains.mot_spin_max
    for t in np.linspace(0.0, 1.0, 21):
        a = thrust_to_actuator(t, e, lo, hi)
        assert lo - 1e-12 <= a <= hi + 1e-12
        assert actuator_to_thrust(a, e, lo, hi) == pytest.approx(t, abs=1e-12)
    # hover 0.39: c solves 0.65 c^2 + 0.35 c = 0.39; PWM 1000 + 1000 a
    c = (-(1 - e) + math.sqrt((1 - e) ** 2 + 4 * e * 0.39)) / (2 * e)
    assert thrust_to_actuator(0.39, e, lo, hi) == pytest.approx(lo + (hi - lo) * c)
    assert thrust_to_actuator(-0.2, e, lo, hi) == lo and thrust_to_actuator(1.5, e, lo, hi) == hi
    assert thrust_to_actuator(0.3, 0.0, lo, hi) == pytest.approx(lo + 0.3 * (hi - lo))
    # a MOT_THST_EXPO that disagrees with the rotors' curve leaves the thrust non-linear
    assert actuator_to_thrust(thrust_to_actuator(0.39, 0.3, lo, hi), e, lo, hi) < 0.39 - 0.02


def test_angle_boost_is_one_over_cos_tilt_up_to_its_limit() -> None:
    for deg in (0.0, 10.0, 30.0, 59.0):
        r = math.radians(deg)
        assert throttle_boosted(0.39, math.cos(r), r) == pytest.approx(0.39 / math.cos(r))
    for deg in np.linspace(0.0, 180.0, 181):
        r = math.radians(deg)
        assert 0.0 <= throttle_boosted(0.39, math.cos(r), r) <= 0.39 * 10.0 + 1e-12
    assert throttle_boosted(0.39, math.cos(math.radians(90.0)), math.radians(90.0)) == \
        pytest.approx(0.0, abs=1e-12)


def test_hover_at_reference_and_boosted_when_tilted(gains: ArduCopterATCGains,
                                                    quad: VehicleParams) -> None:
    hover = hover_fraction(quad)
    atc = ArduCopterATC(gains, quad)
    for _ in range(20):
        cmd = atc.update(LEVEL, DT, attitude_flu=None, rates_flu=(0.0, 0.0, 0.0),
                         throttle=hover)
    assert cmd.thrust_n == pytest.approx(quad.mass_kg * quad.gravity_m_s2, rel=1e-9)
    assert cmd.torque_flu_nm == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)
    tilt = math.radians(30.0)
    leaning = LEVEL._replace(euler_rad=(tilt, 0.0, 0.0))
    atc = ArduCopterATC(gains, quad)
    for _ in range(20):
        cmd = atc.update(leaning, DT, attitude_flu=frames.quat_from_euler((tilt, 0.0, 0.0)),
                         rates_flu=None, throttle=hover)
    assert cmd.thrust_n == pytest.approx(quad.mass_kg * quad.gravity_m_s2 / math.cos(tilt),
                                         rel=1e-6)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_torque_signs_follow_the_rate_command(gains: ArduCopterATCGains, quad: VehicleParams,
                                              axis: int) -> None:
    for sign in (1.0, -1.0):
        atc = ArduCopterATC(gains, quad)
        rates = tuple(sign * 0.5 if k == axis else 0.0 for k in range(3))
        for _ in range(10):
            cmd = atc.update(LEVEL, DT, attitude_flu=None, rates_flu=rates,  # type: ignore
                             throttle=hover_fraction(quad))
        assert cmd.torque_flu_nm[axis] * sign > 0.0
        others = [abs(cmd.torque_flu_nm[k]) for k in range(3) if k != axis]
        assert max(others) < 1e-9


def test_rate_input_is_slewed_by_accel_max_and_not_by_rate_max(gains: ArduCopterATCGains,
                                                               quad: VehicleParams) -> None:
    g = dataclasses.replace(gains, rate_r_max_degs=90.0, rate_p_max_degs=90.0,
                            rate_y_max_degs=60.0)
    atc = ArduCopterATC(g, quad)
    acc = atc.accel_max_rad_s2
    rng = np.random.default_rng(3)
    prev = (0.0, 0.0, 0.0)
    cmd = (5.0, -5.0, 3.0)
    for k in range(600):
        if k % 40 == 0:
            cmd = tuple(rng.uniform(-6.0, 6.0, 3))
        atc.update(LEVEL, DT, attitude_flu=None, rates_flu=cmd, throttle=0.39)  # type: ignore
        now = atc.shaped_rate_flu
        for i in range(3):
            assert abs(now[i] - prev[i]) <= acc[i] * DT * (1 + 1e-9)
        prev = now
    # held long enough, the shaped rate reaches a command beyond ATC_RATE_R_MAX (ArduCopter's
    # input_rate_bf_roll_pitch_yaw applies no rate limit to it)
    atc = ArduCopterATC(g, quad)
    want = math.radians(300.0)
    n = math.ceil(want / (acc[0] * DT)) + 1
    for _ in range(n):
        atc.update(LEVEL, DT, attitude_flu=None, rates_flu=(want, 0.0, 0.0), throttle=0.39)
    assert atc.shaped_rate_flu[0] == pytest.approx(want)


def test_attitude_input_respects_rate_and_accel_max(gains: ArduCopterATCGains,
                                                    quad: VehicleParams) -> None:
    g = dataclasses.replace(gains, rate_r_max_degs=90.0, rate_p_max_degs=90.0,
                            rate_y_max_degs=45.0)
    atc = ArduCopterATC(g, quad)
    acc, rmax = atc.accel_max_rad_s2, atc.rate_max_rad_s
    target = frames.quat_from_euler((math.radians(60.0), math.radians(-40.0), 1.5))
    prev = (0.0, 0.0, 0.0)
    peak = 0.0
    for _ in range(800):
        atc.update(LEVEL, DT, attitude_flu=target, rates_flu=(3.0, 3.0, 3.0), throttle=0.39)
        now = atc.shaped_rate_flu
        peak = max(peak, abs(now[0]) / rmax[0])
        for i in range(3):  # input_shaping_angle holds each axis to its ATC_RATE_*_MAX
            assert abs(now[i]) <= rmax[i] + 1e-9
            assert abs(now[i] - prev[i]) <= acc[i] * DT * (1 + 1e-9)
        prev = now
    assert peak > 0.99  # the limit was reached


def test_zero_throttle_keeps_the_mix_share_of_hover_for_attitude() -> None:
    """At zero throttle the mixer may use mix x hover = 0.5 x 0.39 = 0.195 of collective
    (MOTB.ThrAvMx 0.195 in the shared log), so a roll demand of 0.5 is scaled to 0.78."""
    avg_max = 0.5 * 0.39
    motors, lim = mix_plus(0.5, 0.0, 0.0, 0.0, avg_max, 200.0)
    scale = avg_max / 0.25
    assert motors == pytest.approx((0.0, 2 * 0.25 * scale, avg_max, avg_max))
    assert lim.roll and lim.pitch
    motors, lim = mix_plus(0.2, 0.0, 0.0, 0.39, 0.39, 200.0)  # room: unscaled, collective kept
    assert motors == pytest.approx((0.29, 0.49, 0.39, 0.39)) and not lim.roll


def test_closed_loop_attitude_step_converges(gains: ArduCopterATCGains,
                                             quad: VehicleParams) -> None:
    x0 = list(from_vehicle_state(LEVEL))
    plant = Plant(quad, lambda t: None, DT / 3, tuple(x0), airborne=True)
    plant.release()
    atc = ArduCopterATC(gains, quad)
    goal = (math.radians(20.0), math.radians(-10.0), 0.5)
    target = frames.quat_from_euler(goal)
    peak = 0.0
    for k in range(800):  # 2 s
        s = plant.state(k * DT)
        cmd = atc.update(s, DT, attitude_flu=target, rates_flu=None,
                         throttle=hover_fraction(quad))
        for _ in range(3):
            plant.step(cmd)
        peak = max(peak, s.euler_rad[0])
    final = plant.state(2.0).euler_rad
    assert final == pytest.approx(goal, abs=math.radians(1.0))
    assert peak < goal[0] + math.radians(4.0)


def test_bad_input_is_refused(gains: ArduCopterATCGains, quad: VehicleParams) -> None:
    atc = ArduCopterATC(gains, quad)
    with pytest.raises(ValueError, match="bad input"):
        atc.update(LEVEL, DT, attitude_flu=None, rates_flu=(math.nan, 0.0, 0.0), throttle=0.3)
    with pytest.raises(ValueError, match="bad input"):
        atc.update(LEVEL, 0.0, attitude_flu=None, rates_flu=None, throttle=0.3)


# ------------------------------------------------------------------- (b) the shared flight
