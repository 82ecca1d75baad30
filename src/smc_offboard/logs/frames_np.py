""":mod:`smc_offboard.core.frames` on numpy columns, for logs of 10^5-10^7 samples.

The maps that are plain permutations and sign changes (world NED <-> ENU, body FRD <-> FLU) and
the quaternion frame change are :mod:`smc_offboard.core.frames`' own functions applied to tuples of
arrays; only what ``frames`` writes with scalar ``math`` (wrapping, normalising, quaternion ->
Euler) is restated here with numpy, and ``tests/logs/test_frames_np.py`` pins every function to
its scalar original sample by sample.
"""

from __future__ import annotations

import numpy as np

from smc_offboard.core import frames

Cols3 = tuple[np.ndarray, np.ndarray, np.ndarray]
Cols4 = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def wrap_pi(a: np.ndarray) -> np.ndarray:
    """``a`` wrapped to (-pi, pi], as :func:`frames.wrap_pi`."""
    w = np.fmod(a + np.pi, 2.0 * np.pi)
    w = np.where(w <= 0.0, w + 2.0 * np.pi, w)
    return w - np.pi


def ned_to_enu(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> Cols3:
    """World vectors (position, velocity) NED -> ENU."""
    return frames.ned_to_enu((x, y, z))  # type: ignore[arg-type, return-value]


def frd_to_flu(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> Cols3:
    """Body vectors (rates, torques) FRD -> FLU."""
    return frames.frd_to_flu((x, y, z))  # type: ignore[arg-type, return-value]


def euler_ned_to_enu(roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray) -> Cols3:
    """ZYX Euler of FRD w.r.t. NED -> of FLU w.r.t. ENU (:func:`frames.euler_ned_to_enu`)."""
    return roll, -pitch, wrap_pi(0.5 * np.pi - yaw)


def quat_normalise(q: Cols4) -> tuple[Cols4, np.ndarray]:
    """``q / |q|`` and a mask of the rows that could be normalised (finite, non-zero)."""
    n = np.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2)
    ok = np.isfinite(n) & (n > 0.0)
    safe = np.where(ok, n, 1.0)
    return (q[0] / safe, q[1] / safe, q[2] / safe, q[3] / safe), ok


def euler_from_quat(q: Cols4) -> Cols3:
    """Body-to-world quaternion columns (normalised here) -> ZYX Euler; NaN where ``q`` is zero
    or not finite (:func:`frames.euler_from_quat` raises there)."""
    (w, x, y, z), ok = quat_normalise(q)
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    nan = np.nan
    return np.where(ok, roll, nan), np.where(ok, pitch, nan), np.where(ok, yaw, nan)


def euler_enu_from_quat_ned(q_ned_frd: Cols4) -> Cols3:
    """Attitude quaternion FRD -> NED (PX4's ``q``, MAVLink's ``q``) -> ZYX Euler of FLU w.r.t.
    ENU, through :func:`frames.quat_ned_to_enu`."""
    q, ok = quat_normalise(q_ned_frd)
    q_enu = frames.quat_ned_to_enu(q)  # type: ignore[arg-type]
    e = euler_from_quat(q_enu)  # type: ignore[arg-type]
    return tuple(np.where(ok, c, np.nan) for c in e)  # type: ignore[return-value]
