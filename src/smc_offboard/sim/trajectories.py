"""Reference trajectories of the scenarios, analytic with two derivatives."""

from __future__ import annotations

import math
from collections.abc import Callable

from smc_offboard.core.params import HelixTrajectory, HoverTrajectory, Trajectory, VivianiTrajectory
from smc_offboard.core.types import Reference

TrajectoryFn = Callable[[float], Reference]


def helix(p: HelixTrajectory) -> TrajectoryFn:
    """(x0 + r cos wt, y0 + r sin wt, z0 + vz t): scenario 1 (errata proposal)."""
    r, w, vz = p.radius_m, p.omega_rad_s, p.climb_m_s
    cx, cy, cz = p.center_enu_m
    cz0, yaw = cz + p.z0_m, p.yaw_rad
    nrw, rw = -r * w, r * w
    nrww = nrw * w

    def at(t: float) -> Reference:
        c, s = math.cos(w * t), math.sin(w * t)
        return Reference((cx + r * c, cy + r * s, cz0 + vz * t), (nrw * s, rw * c, vz),
                         (nrww * c, nrww * s, 0.0), yaw)
    return at


def viviani(p: VivianiTrajectory) -> TrajectoryFn:
    """Viviani's curve: (a(1 + cos s), a sin s, z0 + 2a sin(s/2)), s = w t (errata)."""
    a, w = p.a_m, p.omega_rad_s
    z0, yaw = p.z0_m, p.yaw_rad
    a2, naw, aw = 2.0 * a, -a * w, a * w
    naww, hww = naw * w, -0.5 * a * w * w

    def at(t: float) -> Reference:
        s = w * t
        c, sn = math.cos(s), math.sin(s)
        ch, sh = math.cos(0.5 * s), math.sin(0.5 * s)
        return Reference((a * (1.0 + c), a * sn, z0 + a2 * sh), (naw * sn, aw * c, aw * ch),
                         (naww * c, naww * sn, hww * sh), yaw)
    return at


def hover(p: HoverTrajectory) -> TrajectoryFn:
    ref = Reference(p.pos_enu_m, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), p.yaw_rad)
    return lambda t: ref


def make_trajectory(p: Trajectory) -> TrajectoryFn:
    if isinstance(p, HelixTrajectory):
        return helix(p)
    if isinstance(p, VivianiTrajectory):
        return viviani(p)
    return hover(p)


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
