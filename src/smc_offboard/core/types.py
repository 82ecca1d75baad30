"""Typed value objects passed between trajectories, controllers, plant adapters and logs.

Named tuples (immutable; ``._replace`` for a changed copy): the simulator builds several per
step, and numba takes and builds them in the compiled loop (:mod:`smc_offboard.sim.compiled`).

All of them are in the paper's frames: ENU world, FLU body, ZYX Euler angles (phi, theta, psi),
SI units. MAVLink's NED/FRD appears only in :mod:`smc_offboard.core.frames` and the link adapters.
"""

from __future__ import annotations

from typing import NamedTuple

Vec3 = tuple[float, float, float]
Vec4 = tuple[float, float, float, float]

#: Controlled channels, in the order of every :class:`Vec4` below.
CHANNELS = ("z", "phi", "theta", "psi")


class VehicleState(NamedTuple):
    """What a controller sees: pose and rates, from the plant or from telemetry.

    ``euler_rates_rad_s`` is a measured (phi', theta', psi'); None means the controller rebuilds
    it from the body rates, Psi' = W omega, which is all that MAVLink telemetry gives.
    """

    t_s: float
    pos_enu_m: Vec3
    vel_enu_m_s: Vec3
    euler_rad: Vec3
    rates_flu_rad_s: Vec3
    euler_rates_rad_s: Vec3 | None = None


class Reference(NamedTuple):
    """A trajectory sample: position and its two derivatives, yaw and its two derivatives."""

    pos_enu_m: Vec3
    vel_enu_m_s: Vec3
    acc_enu_m_s2: Vec3
    yaw_rad: float = 0.0
    yaw_rate_rad_s: float = 0.0
    yaw_acc_rad_s2: float = 0.0


class Command(NamedTuple):
    """Virtual control u = [T, tau]^T of eq (3): collective thrust along body +z, FLU torques."""

    thrust_n: float
    torque_flu_nm: Vec3


class ControlStatus(NamedTuple):
    """A controller's internals for logs and figures, per channel (z, phi, theta, psi).

    ``u_eq`` and ``u_sw`` are the equivalent and switching parts of the desired second
    derivative of each output (m/s^2 for z, rad/s^2 for the angles): e'' = u_eq + u_sw.
    """

    sigma: Vec4
    error: Vec4
    error_rate: Vec4
    u_eq: Vec4
    u_sw: Vec4
    attitude_ref_rad: Vec3
    body_rate_des_flu_rad_s: Vec3 = (0.0, 0.0, 0.0)
    """The attitude channels as a rate command: omega = W^-1 (Psi'_ref + e'_manifold), the
    body rates that put each Euler channel on its sliding manifold (``rates`` output)."""
