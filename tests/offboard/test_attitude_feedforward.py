"""The ``attitude`` output's Euler-rate feed-forward (``outputs.attitude_feedforward``) checked
against what the autopilots do with it: PX4's attitude controller (``px4_cascade.AttitudeControl``,
PX4's ``AttitudeControl::update``) must turn the lead and the yaw rate into the body rates
W^-1 Psi'_ff; ArduCopter's body rates must be the ones whose Euler rates (the plant's
kinematics, eqs (23)-(25)) are Psi'_ff."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from smc_offboard.autopilots.normalisation import FullScale
from smc_offboard.autopilots.px4_cascade import AttitudeControl
from smc_offboard.core import frames
from smc_offboard.core.params import load_gains
from smc_offboard.core.types import Command, ControlStatus
from smc_offboard.model.dynamics import euler_rates
from smc_offboard.offboard.outputs import (
    IGNORE_ROLL_PITCH_RATES,
    attitude_feedforward,
    make_setpoint,
)

ANGLES = st.tuples(st.floats(-0.6, 0.6), st.floats(-0.6, 0.6), st.floats(-3.0, 3.0))
RATES = st.tuples(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5), st.floats(-1.5, 1.5))


def _px4_rates(att: tuple, ff: tuple, yaw_weight: float) -> tuple:
    """The body rates (FLU) PX4's attitude controller asks for at the reference attitude, given
    the setpoint ``attitude_feedforward`` makes (the SITL's decoding: FRD -> FLU)."""
    g = load_gains("px4_cascade").attitude
    att_sp, rates_frd, mask = attitude_feedforward(att, ff, (g.roll_p, g.pitch_p, g.yaw_p),
                                                   "lead")
    assert mask == IGNORE_ROLL_PITCH_RATES
    yawspeed = frames.frd_to_flu(rates_frd)[2]
    ctrl = AttitudeControl(g, yaw_weight)
    ctrl.rate_max = (math.inf, math.inf, math.inf)
    return ctrl.update(frames.quat_from_euler(att), frames.quat_from_euler(att_sp), yawspeed)


@settings(max_examples=200, deadline=None)
@given(att=ANGLES, ff=RATES)
def test_px4_lead_and_yaw_rate_become_the_feed_forward_body_rates(att, ff):
    """GIVEN the vehicle at its reference attitude WHEN PX4's attitude P meets the led setpoint
    and the yaw-rate feed-forward THEN its body-rate setpoint has the Euler rates Psi'_ff
    (to second order in the lead, |lead| <= 0.35 rad here: 1 %)."""
    w = _px4_rates(att, ff, 1.0)
    got = euler_rates(att, w)
    scale = max(1.0, max(map(abs, ff)))
    assert all(abs(a - b) <= 0.01 * scale for a, b in zip(got, ff, strict=True)), (got, ff)


def test_px4_lead_holds_with_yaw_weighting():
    """PX4's MC_YAW_WEIGHT (0.4 by default in PX4) scales the yaw error down and its gain up:
    the first-order result is the same."""
    att, ff = (0.3, -0.2, 1.0), (0.8, -0.6, 0.5)
    got = euler_rates(att, _px4_rates(att, ff, 0.4))
    assert got == pytest.approx(ff, abs=0.02)


def test_px4_without_feed_forward_gets_the_plain_reference():
    att = (0.1, 0.2, 0.3)
    att_sp, rates, _ = attitude_feedforward(att, (0.0, 0.0, 0.0), (6.5, 6.5, 2.8), "lead")
    assert att_sp == pytest.approx(att, abs=1e-12)
    assert rates[2] == 0.0


def test_an_unknown_gain_gives_no_lead_but_keeps_the_yaw_rate():
    att = (0.1, 0.2, 0.3)
    att_sp, rates, _ = attitude_feedforward(att, (1.0, 1.0, 0.7), (math.inf,) * 3, "lead")
    assert att_sp == pytest.approx(att, abs=1e-12)
    assert frames.frd_to_flu(rates)[2] == pytest.approx(0.7)


@settings(max_examples=200, deadline=None)
@given(att=ANGLES, ff=RATES)
def test_ardupilot_body_rates_are_the_euler_rates_inverse(att, ff):
    """ArduCopter takes all three body rates with the attitude; ``input_quaternion`` targets
    ``attitude_desired_quat * ang_vel_body`` (q v q*): that must be the body rate whose Euler
    rates are Psi'_ff at the reference attitude."""
    att_sp, rates_frd, mask = attitude_feedforward(att, ff, (4.5, 4.5, 4.5), "body_rates")
    assert mask == 0 and att_sp == att
    q = frames.quat_enu_to_ned(frames.quat_from_euler(att))
    target = frames.quat_rotate(q, rates_frd)  # what ArduCopter makes of them
    got = euler_rates(att, frames.frd_to_flu(target))
    assert got == pytest.approx(ff, abs=1e-9)


def test_make_setpoint_carries_the_feed_forward_and_still_limits_the_tilt():
    status = ControlStatus((0.0,) * 4, (0.0,) * 4, (0.0,) * 4, (0.0,) * 4, (0.0,) * 4,
                           (0.5, 0.0, 0.0), (0.0, 0.0, 0.0))
    fs = FullScale(20.0, 1.0, 1.0)
    sp = make_setpoint("attitude", Command(10.0, (0.0, 0.0, 0.0)), status, fs,
                       math.radians(35.0), (0.0, 1.0),
                       ((2.0, 0.0, 0.0), (6.5, 6.5, 2.8), "lead"))
    roll = frames.euler_ned_to_enu(frames.euler_from_quat(sp.q_ned_frd))[0]
    assert roll == pytest.approx(math.radians(35.0), abs=1e-6)  # 0.5 + 2/6.5 cut to 35 deg
    with pytest.raises(ValueError, match="feed-forward style"):
        attitude_feedforward((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 1.0, 1.0), "sideways")
