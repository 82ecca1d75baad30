"""GIVEN random attitudes and vectors, WHEN converted by the numpy frames and by frames.py,
THEN they agree sample by sample (the batch readers are pinned to the one frames module)."""

from __future__ import annotations

import math

import numpy as np
from numpy.testing import assert_allclose

from smc_offboard.core import frames
from smc_offboard.logs import frames_np

RNG = np.random.default_rng(3)


def test_wrap_and_euler_ned_to_enu_equal_frames_py() -> None:
    e = RNG.uniform(-4, 4, (3, 500))
    e[2, :5] = [math.pi, -math.pi, 0.5 * math.pi, 1.5 * math.pi, -0.5 * math.pi]
    got = np.array(frames_np.euler_ned_to_enu(*e))
    ref = np.array([frames.euler_ned_to_enu(tuple(c)) for c in e.T]).T
    assert_allclose(got, ref, rtol=0, atol=1e-15)


def test_quaternion_to_euler_equals_frames_py_and_rejects_zero() -> None:
    q = RNG.normal(size=(4, 500))
    q[:, 0] = 0.0
    q[1, 1] = np.nan
    got = np.array(frames_np.euler_enu_from_quat_ned(tuple(q)))
    for k in range(2, 500):
        ref = frames.euler_from_quat(frames.quat_ned_to_enu(frames.quat_normalise(
            tuple(q[:, k]))))
        assert_allclose(got[:, k], ref, rtol=0, atol=1e-12)
    assert np.all(np.isnan(got[:, :2]))


def test_world_and_body_maps_equal_frames_py() -> None:
    v = RNG.normal(size=(3, 50))
    assert_allclose(np.array(frames_np.ned_to_enu(*v)),
                    np.array([frames.ned_to_enu(tuple(c)) for c in v.T]).T)
    assert_allclose(np.array(frames_np.frd_to_flu(*v)),
                    np.array([frames.frd_to_flu(tuple(c)) for c in v.T]).T)
