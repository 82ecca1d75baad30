"""Saturation of :mod:`smc_offboard.control.sosmc_hw`: a scalar clamp and the command nearest
to (T, tau) inside the "+" mixer's motor envelope (eqs H7-H8)."""

from __future__ import annotations

from smc_offboard.core.params import VehicleParams
from smc_offboard.core.types import Command, Vec3

#: Relative floating-point margin kept inside the motor envelope (the mixer's test is exact).
_INSIDE = 1e-9


def clamp(v: float, lo: float, hi: float) -> float:
    """``v`` limited to [lo, hi] (a NaN passes through)."""
    return lo if v < lo else hi if v > hi else v


def limit_command(thrust_n: float, tau: Vec3, p: VehicleParams, yaw_reserve: float) -> Command:
    """The command nearest to (T, tau) inside 0 <= Omega_i^2 <= Omega_max^2, axis by axis:
    T as given (the caller keeps it in [0, T_max]), roll and pitch each within (1 - yaw_reserve)
    of the room left at that T, yaw within what remains (eqs H7-H8)."""
    b, d, arm = p.thrust_coeff_n_s2, p.drag_coeff_nm_s2, p.arm_length_m
    top = p.omega_max_rad_s * p.omega_max_rad_s
    margin = _INSIDE * top
    ct = thrust_n / (4.0 * b)
    room = max(min(ct, top - ct) - margin, 0.0)
    cr = 1.0 / (2.0 * b * arm)
    lim_rp = (1.0 - yaw_reserve) * room / cr
    tx = clamp(tau[0], -lim_rp, lim_rp)
    ty = clamp(tau[1], -lim_rp, lim_rp)
    a, q = abs(tx) * cr, abs(ty) * cr
    lo = max(a + ct - top, q - ct) + margin
    hi = min(ct - a, top - ct - q) - margin
    cz = clamp(tau[2] / (4.0 * d), min(lo, 0.0), max(hi, 0.0))
    return Command(thrust_n, (tx, ty, 4.0 * d * cz))
