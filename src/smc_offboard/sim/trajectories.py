"""Reference trajectories of the scenarios, analytic with two derivatives."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

from smc_offboard.core.params import (
    HelixTrajectory,
    Trajectory,
    VivianiTrajectory,
)
from smc_offboard.core.types import Reference

TrajectoryFn = Callable[[float], Reference]

#: :class:`TrajectoryConstants`' kinds
HELIX, VIVIANI, HOVER = 0, 1, 2


class TrajectoryConstants(NamedTuple):
    """A scenario's trajectory as numbers: its kind and what :func:`reference_at` takes of it
    (so that the compiled loop, :mod:`smc_offboard.sim.compiled_hw`, evaluates it too)."""

    kind: int
    q: tuple[float, float, float, float, float, float, float, float, float, float]


def trajectory_constants(p: Trajectory) -> TrajectoryConstants:
    """The numbers of ``p``'s closure (:func:`make_trajectory`), computed once."""
    if isinstance(p, HelixTrajectory):
        r, w, vz = p.radius_m, p.omega_rad_s, p.climb_m_s
        cx, cy, cz = p.center_enu_m
        nrw, rw = -r * w, r * w
        q: tuple[float, ...] = (r, w, vz, cx, cy, cz + p.z0_m, p.yaw_rad, nrw, rw, nrw * w)
        kind = HELIX
    elif isinstance(p, VivianiTrajectory):
        a, w = p.a_m, p.omega_rad_s
        naw = -a * w
        q = (a, w, p.z0_m, p.yaw_rad, 2.0 * a, naw, a * w, naw * w, -0.5 * a * w * w, 0.0)
        kind = VIVIANI
    else:
        q = (*p.pos_enu_m, p.yaw_rad, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        kind = HOVER
    return TrajectoryConstants(kind, tuple(float(v) for v in q))  # type: ignore[arg-type]


def helix_at(q: tuple[float, ...], t: float) -> Reference:
    """(x0 + r cos wt, y0 + r sin wt, z0 + vz t): scenario 1 (errata proposal)."""
    r, w, vz, cx, cy, cz0, yaw, nrw, rw, nrww = q
    c, s = math.cos(w * t), math.sin(w * t)
    return Reference((cx + r * c, cy + r * s, cz0 + vz * t), (nrw * s, rw * c, vz),
                     (nrww * c, nrww * s, 0.0), yaw, 0.0, 0.0)


def viviani_at(q: tuple[float, ...], t: float) -> Reference:
    """Viviani's curve: (a(1 + cos s), a sin s, z0 + 2a sin(s/2)), s = w t (errata)."""
    a, w, z0, yaw, a2, naw, aw, naww, hww, _ = q
    s = w * t
    c, sn = math.cos(s), math.sin(s)
    ch, sh = math.cos(0.5 * s), math.sin(0.5 * s)
    return Reference((a * (1.0 + c), a * sn, z0 + a2 * sh), (naw * sn, aw * c, aw * ch),
                     (naww * c, naww * sn, hww * sh), yaw, 0.0, 0.0)


def hover_at(q: tuple[float, ...], t: float) -> Reference:
    """A fixed point with fixed yaw."""
    z3 = (0.0, 0.0, 0.0)
    return Reference((q[0], q[1], q[2]), z3, z3, q[3], 0.0, 0.0)


def reference_at(k: TrajectoryConstants, t: float) -> Reference:
    """The reference of the trajectory ``k`` at t."""
    if k.kind == HELIX:
        return helix_at(k.q, t)
    if k.kind == VIVIANI:
        return viviani_at(k.q, t)
    return hover_at(k.q, t)


def make_trajectory(p: Trajectory) -> TrajectoryFn:
    """t -> the reference of ``p`` (:func:`reference_at`; a hover's one object)."""
    k = trajectory_constants(p)
    if k.kind == HOVER:
        ref = hover_at(k.q, 0.0)
        return lambda t: ref
    at = helix_at if k.kind == HELIX else viviani_at
    q = k.q
    return lambda t: at(q, t)


def transition(p0: tuple[float, float, float], yaw0: float, p1: tuple[float, float, float],
               yaw1: float, duration_s: float) -> TrajectoryFn:
    """A rest-to-rest quintic (min-jerk) from (p0, yaw0) to (p1, yaw1), then hold at p1.

    s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 has zero velocity and acceleration at both ends;
    yaw takes the short way round.
    """
    dp = tuple(b - a for a, b in zip(p0, p1, strict=True))
    dyaw = math.remainder(yaw1 - yaw0, 2.0 * math.pi)
    T = max(duration_s, 1e-6)

    def at(t: float) -> Reference:
        tau = min(max(t / T, 0.0), 1.0)
        s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)
        ds = 30.0 * tau * tau * (1.0 - tau) ** 2 / T if 0.0 < tau < 1.0 else 0.0
        dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (T * T) if 0.0 < tau < 1.0 else 0.0
        pos = (p0[0] + s * dp[0], p0[1] + s * dp[1], p0[2] + s * dp[2])
        vel = (ds * dp[0], ds * dp[1], ds * dp[2])
        acc = (dds * dp[0], dds * dp[1], dds * dp[2])
        return Reference(pos, vel, acc, math.remainder(yaw0 + s * dyaw, 2.0 * math.pi),
                         ds * dyaw, dds * dyaw)
    return at
