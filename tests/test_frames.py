"""Frames: round trips, known vectors, quaternion vs Euler consistency, against eq (6)'s R."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from smc_offboard.core import frames
from smc_offboard.model.dynamics import rotation

finite = st.floats(-1e3, 1e3, allow_nan=False)
vec = st.tuples(finite, finite, finite)
angle = st.floats(-math.pi, math.pi)
# pitch away from +-pi/2, where ZYX roll and yaw are not unique
euler = st.tuples(angle, st.floats(-1.5, 1.5), angle)


def close(a, b, tol=1e-9):
    return all(abs(x - y) <= tol for x, y in zip(a, b, strict=True))


def angle_close(a, b, tol=1e-9):
    return all(abs(frames.wrap_pi(x - y)) <= tol for x, y in zip(a, b, strict=True))


def same_rotation(q1, q2, tol=1e-9):
    return close(q1, q2, tol) or close(q1, tuple(-c for c in q2), tol)


def matrix_of(q):
    cols = [frames.quat_rotate(q, e) for e in ((1, 0, 0), (0, 1, 0), (0, 0, 1))]
    return tuple(tuple(cols[j][i] for j in range(3)) for i in range(3))


def test_known_world_and_body_vectors():
    # GIVEN one metre east, north, up  THEN NED reads (north, east, down)
    assert frames.enu_to_ned((1.0, 0.0, 0.0)) == (0.0, 1.0, 0.0)
    assert frames.enu_to_ned((0.0, 1.0, 0.0)) == (1.0, 0.0, 0.0)
    assert frames.enu_to_ned((0.0, 0.0, 1.0)) == (0.0, 0.0, -1.0)
    assert frames.flu_to_frd((0.0, 1.0, 0.0)) == (0.0, -1.0, 0.0)
    assert frames.flu_to_frd((0.0, 0.0, 1.0)) == (0.0, 0.0, -1.0)
    assert frames.flu_to_frd((1.0, 0.0, 0.0)) == (1.0, 0.0, 0.0)


@given(vec)
def test_vector_round_trips(v):
    assert frames.ned_to_enu(frames.enu_to_ned(v)) == v
    assert frames.frd_to_flu(frames.flu_to_frd(v)) == v


@pytest.mark.parametrize(("a", "w"), [(0.0, 0.0), (math.pi, math.pi), (-math.pi, math.pi),
                                      (3 * math.pi, math.pi), (1.5 * math.pi, -0.5 * math.pi),
                                      (-0.25, -0.25)])
def test_wrap_pi(a, w):
    assert frames.wrap_pi(a) == pytest.approx(w)


def test_known_euler():
    # facing east in ENU (yaw 0) is yaw 90 deg in NED; facing north (ENU yaw 90) is NED yaw 0
    assert close(frames.euler_enu_to_ned((0.0, 0.0, 0.0)), (0.0, 0.0, math.pi / 2))
    assert close(frames.euler_enu_to_ned((0.0, 0.0, math.pi / 2)), (0.0, 0.0, 0.0))
    assert close(frames.euler_enu_to_ned((0.1, 0.2, math.pi)), (0.1, -0.2, -math.pi / 2))
    # facing west: ENU yaw pi -> NED yaw -pi/2; ENU yaw -pi/2 (south) -> NED pi (wrapped, not -pi)
    assert frames.euler_enu_to_ned((0.0, 0.0, -math.pi / 2))[2] == pytest.approx(math.pi)


@given(euler)
def test_euler_round_trip(e):
    assert angle_close(frames.euler_ned_to_enu(frames.euler_enu_to_ned(e)), e)


@given(euler)
def test_quat_from_euler_matches_eq6_rotation(e):
    # GIVEN Euler angles  THEN the quaternion's matrix is R(phi, theta, psi) of eq (6)
    m = matrix_of(frames.quat_from_euler(e))
    r = rotation(*e)
    assert all(close(m[i], r[i]) for i in range(3))


@given(euler)
def test_euler_quat_round_trip(e):
    assert angle_close(frames.euler_from_quat(frames.quat_from_euler(e)), e, 1e-7)


def test_known_quaternions():
    # level, facing north: FRD = NED, identity
    q = frames.quat_enu_to_ned(frames.quat_from_euler((0.0, 0.0, math.pi / 2)))
    assert same_rotation(q, (1.0, 0.0, 0.0, 0.0))
    # level, facing east (ENU yaw 0): NED yaw +90 deg about down
    q = frames.quat_enu_to_ned(frames.quat_from_euler((0.0, 0.0, 0.0)))
    assert same_rotation(q, (math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)))


@given(euler)
def test_quat_frames_agree_with_euler_frames(e):
    # GIVEN an ENU/FLU attitude  THEN converting the quaternion equals converting the Euler angles
    q_ned = frames.quat_enu_to_ned(frames.quat_from_euler(e))
    assert same_rotation(q_ned, frames.quat_from_euler(frames.euler_enu_to_ned(e)), 1e-9)
    assert angle_close(frames.euler_from_quat(q_ned), frames.euler_enu_to_ned(e), 1e-7)


@given(euler, vec)
def test_quat_frames_map_vectors_consistently(e, v_flu):
    # a body vector taken to the world frame by either route is the same physical vector
    q_enu = frames.quat_from_euler(e)
    q_ned = frames.quat_enu_to_ned(q_enu)
    via_enu = frames.enu_to_ned(frames.quat_rotate(q_enu, v_flu))
    via_ned = frames.quat_rotate(q_ned, frames.flu_to_frd(v_flu))
    assert close(via_enu, via_ned, 1e-6)


@given(euler)
def test_quat_round_trip(e):
    q = frames.quat_from_euler(e)
    assert close(frames.quat_ned_to_enu(frames.quat_enu_to_ned(q)), q)


def test_normalise_rejects_zero_and_nan():
    with pytest.raises(ValueError):
        frames.quat_normalise((0.0, 0.0, 0.0, 0.0))
    with pytest.raises(ValueError):
        frames.quat_normalise((math.nan, 0.0, 0.0, 1.0))


@given(euler)
def test_quat_from_matrix_inverts_rotation(e):
    assert same_rotation(frames.quat_from_matrix(rotation(*e)), frames.quat_from_euler(e))


@given(angle)
def test_yaw_maps_agree_with_euler(y):
    assert frames.yaw_ned_to_enu(y) == pytest.approx(frames.euler_ned_to_enu((0.0, 0.0, y))[2])
    assert frames.yaw_rate_ned_to_enu(0.3) == -0.3


def test_geodetic_known_offsets():
    # GIVEN 1 km north and 1 km east of a point on the equator, 10 m down
    lat, lon, alt = frames.ned_to_geodetic((1000.0, 1000.0, 10.0), 0.0, 0.0, 100.0)
    # THEN one degree is 2 pi R / 360 both ways there, and altitude is 90 m
    assert lat == pytest.approx(1000.0 / (2 * math.pi * frames.EARTH_RADIUS_M / 360))
    assert lon == pytest.approx(lat)
    assert alt == pytest.approx(90.0)
