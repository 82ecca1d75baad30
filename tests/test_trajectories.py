"""Reference trajectories and disturbance signals of the scenarios, against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from smc_offboard.core import params
from smc_offboard.sim.disturbances import make_disturbance
from smc_offboard.sim.trajectories import make_trajectory


def samples(fn, t):
    refs = [fn(float(x)) for x in t]
    return (np.array([r.pos_enu_m for r in refs]), np.array([r.vel_enu_m_s for r in refs]),
            np.array([r.acc_enu_m_s2 for r in refs]))


@pytest.mark.parametrize("scenario", ["s1", "s2", "s3"])
def test_reference_derivatives_match_finite_differences(scenario):
    """GIVEN the scenario trajectory THEN its velocity and acceleration are the time derivatives
    of its position (central differences, 1 ms)."""
    fn = make_trajectory(params.load_scenario(scenario).trajectory)
    h = 1e-3
    t = np.arange(0.0, 40.0, 0.37)
    p_plus, v_plus, _ = samples(fn, t + h)
    p_minus, v_minus, _ = samples(fn, t - h)
    _, v, a = samples(fn, t)
    assert_allclose((p_plus - p_minus) / (2 * h), v, atol=1e-6)
    assert_allclose((v_plus - v_minus) / (2 * h), a, atol=1e-6)


def test_s1_helix_is_the_errata_proposal():
    """(cos 0.5t, sin 0.5t, 2 + 0.1t), yaw 0."""
    fn = make_trajectory(params.load_scenario("s1").trajectory)
    for t in (0.0, 1.3, 7.0, 19.9):
        r = fn(t)
        assert_allclose(r.pos_enu_m, (math.cos(0.5 * t), math.sin(0.5 * t), 2 + 0.1 * t),
                        atol=1e-12)
        assert r.yaw_rad == 0.0


@pytest.mark.parametrize("scenario", ["s2", "s3"])
def test_viviani_lies_on_its_sphere_and_cylinder(scenario):
    """Viviani's curve: on the sphere |p - (0, 0, z0)| = 2a and the cylinder (x - a)^2 + y^2 =
    a^2; it closes after s = 4 pi (t = 40 s at w = 2 pi / 20)."""
    tr = params.load_scenario(scenario).trajectory
    fn = make_trajectory(tr)
    a, z0 = tr.a_m, tr.z0_m
    t = np.linspace(0.0, 40.0, 401)
    p, _, _ = samples(fn, t)
    assert_allclose(np.linalg.norm(p - [0.0, 0.0, z0], axis=1), 2 * a, atol=1e-12)
    assert_allclose((p[:, 0] - a) ** 2 + p[:, 1] ** 2, a * a, atol=1e-12)
    assert_allclose(p[-1], p[0], atol=1e-9)
    assert_allclose(p[0], (2 * a, 0.0, z0), atol=1e-12)


def test_s3_d4_enters_channels_20_to_24_only():
    """d4(t) = 2.5 sin 3t on (20)-(24), i.e. state indices 6..10; nothing on 14-19 and 25."""
    d = make_disturbance(params.load_scenario("s3").disturbances)
    for t in (0.1, 0.7, 2.0, 13.3):
        expected = np.zeros(12)
        expected[6:11] = 2.5 * math.sin(3 * t)
        assert_allclose(d(t), expected, atol=1e-15)


def test_s2_d3_is_a_unit_pulse_on_channel_19_for_the_first_second():
    d = make_disturbance(params.load_scenario("s2").disturbances)
    e = np.zeros(12)
    e[5] = 1.0
    assert_allclose(d(0.0), e)
    assert_allclose(d(0.999), e)
    assert_allclose(d(1.0), np.zeros(12))
    assert make_disturbance(())(0.5) is None
