"""The offboard's prediction of ArduCopter's attitude target under GUIDED body rates
(:mod:`smc_offboard.autopilots.ardupilot_target`), checked against ArduCopter's attitude
controller as the SITL flies it (``smc_offboard.autopilots.ardupilot_atc``, written from
ArduPilot's AC_AttitudeControl): with the
compensation ArduCopter's rate target is the offboard's rate, without it its angle loop adds
P e, while a kinematic disturbance turns the vehicle away from its integrated target."""

from __future__ import annotations

import math

import pytest

from smc_offboard.autopilots.ardupilot_atc import ArduCopterATC
from smc_offboard.autopilots.ardupilot_target import (
    ARMING_DELAY_S,
    SPOOL_TIME_DEFAULT_S,
    ArduCopterRateTarget,
    relaxed_s,
)
from smc_offboard.core import frames
from smc_offboard.core.params import load_ardupilot_atc, load_vehicle
from smc_offboard.core.types import Vec3, VehicleState
from smc_offboard.offboard.calibration import Limits, RateLimiter

LOOP_S = 1.0 / 400.0  # ArduCopter's fast loop
EVERY = 4  # the offboard at 100 Hz


def _fly(compensate: bool, seconds: float = 4.0) -> list[float]:
    """The vehicle turned by ArduCopter's rate target (an ideal rate loop) plus a kinematic
    disturbance in (phi', theta'); the offboard sends a wandering rate, compensated or not.
    Returns |rate target - desired| (rad/s) at each loop of the last second."""
    g = load_ardupilot_atc()
    atc = ArduCopterATC(g, load_vehicle(vehicle="ardupilot-quad"))
    comp = ArduCopterRateTarget((g.ang_rll_p, g.ang_pit_p, g.ang_yaw_p))
    # what the offboard does to every rate it sends: ATC_ACCEL_*_MAX as ArduCopter slews
    limiter = RateLimiter(Limits(accel_max_rad_s2=atc.accel_max_rad_s2))
    q = frames.quat_from_euler((0.0, 0.0, 0.4))
    rate: Vec3 = (0.0, 0.0, 0.0)
    sent: Vec3 = (0.0, 0.0, 0.0)
    desired: Vec3 = (0.0, 0.0, 0.0)
    out = []
    n = int(round(seconds / LOOP_S))
    for k in range(n):
        t = k * LOOP_S
        euler = frames.euler_from_quat(q)
        if k % EVERY == 0:
            desired = (0.3 * math.sin(1.3 * t), -0.2 * math.cos(0.7 * t), 0.25)
            sent = limiter(comp.rates(euler, desired, EVERY * LOOP_S) if compensate
                           else desired, EVERY * LOOP_S)
            comp.sent(sent)
        s = VehicleState(t, (0.0, 0.0, 5.0), (0.0, 0.0, 0.0), euler, rate)
        atc.update(s, LOOP_S, attitude_flu=None, rates_flu=sent, throttle=0.4)
        rate = atc.rate_target_flu
        if k >= n - int(round(1.0 / LOOP_S)):
            out.append(math.dist(rate, desired))
        q = frames.quat_normalise(frames.quat_mul(q, frames.quat_from_rotation_vector(
            (rate[0] * LOOP_S, rate[1] * LOOP_S, rate[2] * LOOP_S))))
        phi, theta, psi = frames.euler_from_quat(q)
        d = 1.5 * math.sin(3.0 * t)
        q = frames.quat_from_euler((phi + d * LOOP_S, theta - 0.8 * d * LOOP_S, psi))
    return out


def test_compensated_rates_are_followed_as_sent() -> None:
    """Within 0.06 rad/s of the offboard's rate while ArduCopter's target is up to 0.28 rad
    away (uncompensated: 1.6 rad/s off, the next test)."""
    err = _fly(compensate=True)
    assert max(err) < 0.06


def test_without_compensation_arducopters_angle_loop_answers_the_disturbance() -> None:
    err = _fly(compensate=False)
    assert max(err) > 0.5


def test_prediction_starts_at_the_vehicle_after_relax() -> None:
    comp = ArduCopterRateTarget((4.5, 4.5, 4.5))
    comp.rates((0.1, 0.0, 0.0), (1.0, 0.0, 0.0), 0.01)
    comp.sent((1.0, 0.0, 0.0))
    moved = comp.rates((0.1, 0.0, 0.0), (0.0, 0.0, 0.0), 0.01)  # target 0.01 rad ahead
    assert moved[0] == pytest.approx(-4.5 * 0.01, rel=1e-6)
    comp.relax()
    assert comp.rates((0.3, -0.2, 1.0), (0.5, 0.1, -0.2), 0.01) == pytest.approx(
        (0.5, 0.1, -0.2), abs=1e-12)


def test_relaxed_for_the_arming_delay_and_the_spool_time() -> None:
    assert relaxed_s({"MOT_SPOOL_TIME": 0.25}) == pytest.approx(ARMING_DELAY_S + 0.25)
    assert relaxed_s({}) == pytest.approx(ARMING_DELAY_S + SPOOL_TIME_DEFAULT_S)
