"""The joint attitude solve shared by the sliding-mode laws (errata: eqs (44)-(45) without their
algebraic loop in Q', R').

Given desired Euler accelerations ``Psi''_des`` (one per channel, from its sliding law):

    omega'_des = W^-1 (Psi''_des - W' omega)                              (from (23)-(25))
    tau        = J omega'_des + omega x J omega + omega x h,  h = I_zzm W_G e_z

and the body rates that put the Euler channels on given Euler rates, ``omega = W^-1 Psi'``.
W is the Euler-rate matrix of eq (8) (errata 1), ``W^-1 = [[1, 0, -s_theta], [0, c_phi,
s_phi c_theta], [0, -s_phi, c_phi c_theta]]``. Pure arithmetic on the trigonometry the caller
already has (``sf, cf, st, ct`` of phi and theta).
"""

from __future__ import annotations

from smc_offboard.core.params import VehicleParams
from smc_offboard.core.types import Vec3

Trig = tuple[float, float, float, float]  # sin phi, cos phi, sin theta, cos theta


def body_acceleration(trig: Trig, rates: Vec3, euler_rates: Vec3, euler_acc: Vec3) -> tuple[
        Vec3, Vec3]:
    """(b, omega'_des): ``b = Psi''_des - W' omega`` and ``omega'_des = W^-1 b``."""
    sf, cf, st, ct = trig
    _, Q, R = rates
    phi_d, th_d, _ = euler_rates
    tt = st / ct
    qs_rc = Q * sf + R * cf
    qc_rs = Q * cf - R * sf
    sec2 = 1.0 / (ct * ct)
    # W' omega, with W of eq (8) fixed
    wd0 = phi_d * qc_rs * tt + th_d * qs_rc * sec2
    wd1 = -phi_d * qs_rc
    wd2 = phi_d * qc_rs / ct + th_d * qs_rc * tt / ct
    b = (euler_acc[0] - wd0, euler_acc[1] - wd1, euler_acc[2] - wd2)
    return b, body_rates(trig, b)


def body_rates(trig: Trig, euler_vec: Vec3) -> Vec3:
    """``W^-1 v``: body rates (or accelerations) of Euler-angle rates (accelerations) ``v``."""
    sf, cf, st, ct = trig
    b0, b1, b2 = euler_vec
    return (b0 - st * b2, cf * b1 + sf * ct * b2, -sf * b1 + cf * ct * b2)


def gyroscopic(v: VehicleParams, rates: Vec3, rotor_speed_sum_rad_s: float) -> Vec3:
    """``omega x J omega + omega x h`` with ``h = (0, 0, I_zzm W_G)`` (errata 4)."""
    P, Q, R = rates
    ixx, iyy, izz = v.ixx_kg_m2, v.iyy_kg_m2, v.izz_kg_m2
    hz = v.rotor_inertia_kg_m2 * rotor_speed_sum_rad_s
    return ((Q * izz * R - R * iyy * Q) + Q * hz, (R * ixx * P - P * izz * R) - P * hz,
            P * iyy * Q - Q * ixx * P)


def torques(v: VehicleParams, rates: Vec3, omega_dot: Vec3, rotor_speed_sum_rad_s: float) -> (
        Vec3):
    """``tau = J omega' + omega x J omega + omega x h``."""
    P, Q, R = rates
    dP, dQ, dR = omega_dot
    ixx, iyy, izz = v.ixx_kg_m2, v.iyy_kg_m2, v.izz_kg_m2
    hz = v.rotor_inertia_kg_m2 * rotor_speed_sum_rad_s
    return (ixx * dP + (Q * izz * R - R * iyy * Q) + Q * hz,
            iyy * dQ + (R * ixx * P - P * izz * R) - P * hz,
            izz * dR + (P * iyy * Q - Q * ixx * P))
