"""Control allocation of eqs (1)-(5): u = [T, tau_x, tau_y, tau_z]^T = A Omega_s.

Rotor layout (FLU body, "+" frame): rotor 1 on +y (left), 2 on +x (front), 3 on -y (right),
4 on -x (back); rotors 1 and 3 turn in the positive direction, 2 and 4 in the negative one (PNP),
so that tau_z = d(Omega_2^2 + Omega_4^2 - Omega_1^2 - Omega_3^2).
"""

from __future__ import annotations

import math

from smc_offboard.core.params import VehicleParams
from smc_offboard.core.types import Vec4


def allocation_matrix(p: VehicleParams) -> list[list[float]]:
    """The matrix A of eq (5)."""
    b, d, bl = p.thrust_coeff_n_s2, p.drag_coeff_nm_s2, p.thrust_coeff_n_s2 * p.arm_length_m
    return [[b, b, b, b], [bl, 0.0, -bl, 0.0], [0.0, -bl, 0.0, bl], [-d, d, -d, d]]


def forward(omega_sq: Vec4, p: VehicleParams) -> Vec4:
    """u = A Omega_s, eqs (1)-(3)."""
    s1, s2, s3, s4 = omega_sq
    b, d, bl = p.thrust_coeff_n_s2, p.drag_coeff_nm_s2, p.thrust_coeff_n_s2 * p.arm_length_m
    return (b * (s1 + s2 + s3 + s4), bl * (s1 - s3), bl * (s4 - s2), d * (s2 + s4 - s1 - s3))


def inverse(u: Vec4, p: VehicleParams) -> Vec4:
    """Omega_s = A^-1 u (closed form); entries may be negative or above Omega_max^2."""
    t, tx, ty, tz = u
    ct = t / (4.0 * p.thrust_coeff_n_s2)
    cz = tz / (4.0 * p.drag_coeff_nm_s2)
    cr = 1.0 / (2.0 * p.thrust_coeff_n_s2 * p.arm_length_m)
    return (ct - cz + tx * cr, ct + cz - ty * cr, ct - cz - tx * cr, ct + cz + ty * cr)


def rotor_speed_sum(omega_sq: Vec4) -> float:
    """W_G = -Omega_1 + Omega_2 - Omega_3 + Omega_4 (errata 4), negative Omega^2 read as 0."""
    s1, s2, s3, s4 = omega_sq
    sqrt = math.sqrt
    return ((sqrt(s2) if s2 > 0.0 else 0.0) + (sqrt(s4) if s4 > 0.0 else 0.0)
            - (sqrt(s1) if s1 > 0.0 else 0.0) - (sqrt(s3) if s3 > 0.0 else 0.0))
