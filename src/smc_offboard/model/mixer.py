"""Mixer: (T, tau) -> Omega^2 per rotor within 0 <= Omega_i^2 <= Omega_max^2.

Desaturation priority (as PX4's sequential desaturation, roll/pitch first): roll and pitch
torques are kept and scaled down only if their spread alone exceeds the motor range; then as
much of the yaw torque as fits; collective thrust comes last and is shifted into whatever range
is left. With no saturation, the result is exactly ``A^-1 u`` of eq (5).
"""

from __future__ import annotations

from dataclasses import dataclass

from smc_offboard import allocation
from smc_offboard.params import VehicleParams
from smc_offboard.types import Vec4


@dataclass(frozen=True, slots=True)
class MixerOutput:
    omega_sq: Vec4
    saturated: bool


def _spread(a: Vec4) -> float:
    return max(a) - min(a)


def mix(thrust_n: float, tx: float, ty: float, tz: float, p: VehicleParams) -> MixerOutput:
    """Allocate u = [T, tau]^T to rotor speeds squared with the priority above."""
    top = p.omega_max_rad_s * p.omega_max_rad_s
    ideal = allocation.inverse((thrust_n, tx, ty, tz), p)
    if min(ideal) >= 0.0 and max(ideal) <= top:
        return MixerOutput(ideal, False)
    rp = allocation.inverse((0.0, tx, ty, 0.0), p)
    spread = _spread(rp)
    if spread > top:
        k = top / spread
        rp = (rp[0] * k, rp[1] * k, rp[2] * k, rp[3] * k)
    yaw = allocation.inverse((0.0, 0.0, 0.0, tz), p)

    def with_yaw(k: float) -> Vec4:
        return (rp[0] + k * yaw[0], rp[1] + k * yaw[1], rp[2] + k * yaw[2], rp[3] + k * yaw[3])

    diff = with_yaw(1.0)
    if _spread(diff) > top:  # largest yaw share that fits; spread is convex in k
        lo, hi = 0.0, 1.0
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if _spread(with_yaw(mid)) <= top else (lo, mid)
        diff = with_yaw(lo)
    base = thrust_n / (4.0 * p.thrust_coeff_n_s2)
    base = min(max(base, -min(diff)), top - max(diff))
    out = tuple(min(max(base + di, 0.0), top) for di in diff)
    return MixerOutput(out, True)  # type: ignore[arg-type]
