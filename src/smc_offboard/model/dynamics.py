"""The quadrotor plant, eqs (14)-(25), as one pure function, with every erratum fixed.

State ``x = (x, y, z, u, v, w, P, Q, R, phi, theta, psi)``: position in the ENU world frame,
linear and angular velocity in the FLU body frame, ZYX Euler angles. Index ``i`` of the state is
the paper's equation ``14 + i``, which is how scenario files name disturbance channels.

Fixed typos (``../shared/paper/errata.md``): eq (8)/(23) row 1 is ``[1, s_phi t_theta,
c_phi t_theta]``; gravity in the body frame is ``R^T [0 0 -mg]^T``; (21) divides by ``Iyy``; the
gyroscopic term is ``-omega x h`` with ``h = I_zzm W_G e_z``, so (20) carries ``-I_zzm Q W_G / Ixx``
and (21) ``+I_zzm P W_G / Iyy`` (the sign convention of Bouabdallah et al.).

Drag, which the paper's plant lacks (zero in ``params/vehicle.yaml``, so its runs are unchanged):
per FLU body axis a force ``-(k_lin + k_quad |v_i|) v_i`` on the body velocity (17)-(19), and
a rotational damping moment ``-k_w omega_i`` (20)-(22). PX4 SIH's ``F = -SIH_KDV v`` (world
frame, isotropic, so the same in the body) and ``M = -SIH_KDW omega`` are the linear case; the
velocity is the ground velocity (a wind's air-relative correction is the world's,
:class:`smc_offboard.conditions.world.World`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple

from smc_offboard.core.params import VehicleParams
from smc_offboard.core.types import Vec3, VehicleState

State = Sequence[float]

#: Names of the 12 states, index i = paper equation 14 + i.
STATE_NAMES = ("x", "y", "z", "u", "v", "w", "P", "Q", "R", "phi", "theta", "psi")
FIRST_CHANNEL_EQ = 14


class PlantInput(NamedTuple):
    """What the actuators apply over one step: thrust (N), FLU torques (N m), W_G (rad/s)
    (a tuple: built on every plant step)."""

    thrust_n: float
    torque_x_nm: float
    torque_y_nm: float
    torque_z_nm: float
    rotor_speed_sum_rad_s: float = 0.0


class PlantConstants(NamedTuple):
    """Vehicle constants pre-combined for :func:`derivatives` (a tuple: unpacked per call)."""

    inv_mass: float
    g: float
    a1: float  # (Iyy - Izz) / Ixx, eq (20)
    b1: float  # (Izz - Ixx) / Iyy, eq (21), errata 3
    d1: float  # (Ixx - Iyy) / Izz, eq (22)
    inv_ixx: float
    inv_iyy: float
    inv_izz: float
    a2: float  # I_zzm / Ixx
    b2: float  # I_zzm / Iyy
    lin_x: float  # linear drag / m per FLU axis (1/s), (17)-(19)
    lin_y: float
    lin_z: float
    quad_x: float  # quadratic drag / m per FLU axis (1/m)
    quad_y: float
    quad_z: float
    damp_x: float  # rotational damping / I per axis (1/s), (20)-(22)
    damp_y: float
    damp_z: float

    @classmethod
    def of(cls, p: VehicleParams) -> PlantConstants:
        ixx, iyy, izz = p.ixx_kg_m2, p.iyy_kg_m2, p.izz_kg_m2
        m = p.mass_kg
        (lx, ly, lz), (qx, qy, qz) = p.drag_linear_n_s_m, p.drag_quadratic_n_s2_m2
        wx, wy, wz = p.damping_nm_s_rad
        return cls(1.0 / m, p.gravity_m_s2, (iyy - izz) / ixx, (izz - ixx) / iyy,
                   (ixx - iyy) / izz, 1.0 / ixx, 1.0 / iyy, 1.0 / izz,
                   p.rotor_inertia_kg_m2 / ixx, p.rotor_inertia_kg_m2 / iyy,
                   lx / m, ly / m, lz / m, qx / m, qy / m, qz / m, wx / ixx, wy / iyy, wz / izz)


def axis_drag(k_lin: Any, k_quad: Any, v: Any) -> Any:
    """Drag along one body axis at the velocity ``v`` along it, -(k_lin + k_quad |v|) v: a force
    with the vehicle file's coefficients, an acceleration with them over the mass (17)-(19)."""
    return -(k_lin + k_quad * abs(v)) * v


def derivatives(x: Sequence[Any], u: PlantInput, c: PlantConstants,
                d: Sequence[Any] | None = None, sin: Any = math.sin, cos: Any = math.cos) -> (
        tuple[Any, ...]):
    """x' = f(x, u) of eqs (14)-(25), a 12-tuple; ``d`` (12 values or None) is added channel by
    channel.

    Plain arithmetic: with ``sin=np.sin, cos=np.cos`` every state, input, constant and ``d``
    may be a numpy array of shape (N,) (the batch engine, :mod:`smc_offboard.batch`), with the
    same operations in the same order, so each sample's result is the scalar one bit for bit.
    A tuple, not a list: in the compiled loop a list is an allocation and reference counts,
    four times per plant step.
    """
    _, _, _, vu, vv, vw, P, Q, R, phi, th, psi = x
    (inv_mass, g, a1, b1, d1, inv_ixx, inv_iyy, inv_izz, a2, b2,
     lin_x, lin_y, lin_z, quad_x, quad_y, quad_z, damp_x, damp_y, damp_z) = c
    sf, cf = sin(phi), cos(phi)
    st, ct = sin(th), cos(th)
    sp, cp = sin(psi), cos(psi)
    thrust, tau_x, tau_y, tau_z, wg = u
    qs_rc = Q * sf + R * cf
    sf_st, cf_st = sf * st, cf * st
    out = (
        ct * cp * vu + (sf_st * cp - cf * sp) * vv + (cf_st * cp + sf * sp) * vw,  # (14)
        ct * sp * vu + (sf_st * sp + cf * cp) * vv + (cf_st * sp - sf * cp) * vw,  # (15)
        -st * vu + sf * ct * vv + cf * ct * vw,  # (16)
        R * vv - Q * vw + g * st + axis_drag(lin_x, quad_x, vu),  # (17)
        P * vw - R * vu - g * sf * ct + axis_drag(lin_y, quad_y, vv),  # (18)
        Q * vu - P * vv - g * cf * ct + thrust * inv_mass + axis_drag(lin_z, quad_z, vw),  # (19)
        a1 * Q * R + tau_x * inv_ixx - a2 * Q * wg - damp_x * P,  # (20)
        b1 * P * R + tau_y * inv_iyy + b2 * P * wg - damp_y * Q,  # (21)
        d1 * P * Q + tau_z * inv_izz - damp_z * R,  # (22)
        P + qs_rc * st / ct,  # (23)
        Q * cf - R * sf,  # (24)
        qs_rc / ct,  # (25)
    )
    if d is None:
        return out
    return (out[0] + d[0], out[1] + d[1], out[2] + d[2], out[3] + d[3], out[4] + d[4],
            out[5] + d[5], out[6] + d[6], out[7] + d[7], out[8] + d[8], out[9] + d[9],
            out[10] + d[10], out[11] + d[11])


def rotation(phi: Any, theta: Any, psi: Any, sin: Any = math.sin, cos: Any = math.cos) -> (
        tuple[Vec3, Vec3, Vec3]):
    """R(phi, theta, psi) of eq (6), body (FLU) to world (ENU), as three rows (on arrays with
    numpy's sin and cos, as :func:`derivatives`)."""
    sf, cf = sin(phi), cos(phi)
    st, ct = sin(theta), cos(theta)
    sp, cp = sin(psi), cos(psi)
    return ((ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp),
            (ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp),
            (-st, sf * ct, cf * ct))


def euler_rates(euler: Vec3, rates_flu: Vec3, sin: Any = math.sin, cos: Any = math.cos) -> Vec3:
    """Psi' = W(phi, theta) omega, eqs (7)-(8) fixed, i.e. (23)-(25) (on arrays with numpy's
    sin and cos, as :func:`derivatives`)."""
    phi, th, _ = euler
    P, Q, R = rates_flu
    sf, cf = sin(phi), cos(phi)
    qs_rc = Q * sf + R * cf
    ct = cos(th)
    return (P + qs_rc * sin(th) / ct, Q * cf - R * sf, qs_rc / ct)


def world_velocity(x: Sequence[float]) -> Vec3:
    """The world-frame velocity of plant state ``x``: x' = R v (eqs 14-16)."""
    (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = rotation(x[9], x[10], x[11])
    u, v, w = x[3], x[4], x[5]
    return (a0 * u + a1 * v + a2 * w, b0 * u + b1 * v + b2 * w, c0 * u + c1 * v + c2 * w)


def to_vehicle_state(t: float, x: Sequence[float],
                     euler_rates_rad_s: Vec3 | None = None) -> VehicleState:
    """The controller's view of a plant state (velocity in the world frame)."""
    return VehicleState(t, (x[0], x[1], x[2]), world_velocity(x), (x[9], x[10], x[11]),
                        (x[6], x[7], x[8]), euler_rates_rad_s)


def from_vehicle_state(s: VehicleState) -> tuple[float, ...]:
    """The plant state of a :class:`VehicleState`: body velocity v = R^T x'."""
    rows = rotation(*s.euler_rad)
    vb = tuple(sum(rows[i][j] * s.vel_enu_m_s[i] for i in range(3)) for j in range(3))
    return (*s.pos_enu_m, *vb, *s.rates_flu_rad_s, *s.euler_rad)
