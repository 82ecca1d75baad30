"""Mixer: (T, tau) -> Omega^2 per rotor within 0 <= Omega_i^2 <= Omega_max^2.

With no saturation the result is exactly ``A^-1 u`` of eq (5). Otherwise the priority follows
PX4's sequential desaturation (``ControlAllocationSequentialDesaturation``):

1. roll and pitch torques are kept; only if their spread alone exceeds the motor range are
   they scaled down together (direction kept);
2. collective thrust is the feasible one nearest to the demand;
3. yaw torque comes last: the largest share of it that fits while the collective moves by at
   most 15 % of full-scale thrust (PX4 allows yaw a 15 % thrust reduction; here it may also raise
   thrust by as much, so that yaw keeps authority at zero thrust).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from smc_offboard.core.params import VehicleParams
from smc_offboard.core.types import Vec4
from smc_offboard.model import allocation

YAW_THRUST_SHARE = 0.15
#: Demands beyond this many full scales saturate anyway; clamping them avoids inf * 0.
_MAX_FULL_SCALES = 1e3


class MixerOutput(NamedTuple):
    omega_sq: Vec4
    saturated: bool


def _shift(a: Vec4, k: float, b: Vec4) -> Vec4:
    return (a[0] + k * b[0], a[1] + k * b[1], a[2] + k * b[2], a[3] + k * b[3])


def _clamp(v: float, lim: float) -> float:
    return -lim if v < -lim else (lim if v > lim else v)


def _collective_range(rp: Vec4, yaw: Vec4, k: float, base: float, room: float,
                      top: float) -> tuple[float, float]:
    """The collective Omega^2 that keeps every rotor in range with roll/pitch ``rp`` and the
    yaw share ``k`` of ``yaw``, within ``room`` of ``base``."""
    d = _shift(rp, k, yaw)
    return max(-min(d), base - room), min(top - max(d), base + room)


def mix(thrust_n: float, tx: float, ty: float, tz: float, p: VehicleParams) -> MixerOutput:
    """Allocate u = [T, tau]^T to rotor speeds squared with the priority above.

    Raises ValueError for a non-finite demand (callers reject those before the mixer).
    """
    require_finite(thrust_n, tx, ty, tz)
    return mix_finite(thrust_n, tx, ty, tz, p)


def require_finite(thrust_n: float, tx: float, ty: float, tz: float) -> None:
    """ValueError naming a demand that is not finite (what the mixer cannot allocate)."""
    if not all(math.isfinite(v) for v in (thrust_n, tx, ty, tz)):
        raise ValueError(f"non-finite mixer input {(thrust_n, tx, ty, tz)}")


def mix_finite(thrust_n: float, tx: float, ty: float, tz: float, p: VehicleParams) -> (
        MixerOutput):
    """:func:`mix` of a finite demand (plain arithmetic on ``p``'s fields: the compiled
    simulator, :mod:`smc_offboard.sim.compiled`, runs it too)."""
    top = p.omega_max_rad_s * p.omega_max_rad_s
    ideal = allocation.inverse((thrust_n, tx, ty, tz), p)
    if min(ideal) >= 0.0 and max(ideal) <= top:
        return MixerOutput(ideal, False)
    b = p.thrust_coeff_n_s2
    lim_t = _MAX_FULL_SCALES * 4.0 * b * top
    lim_rp = _MAX_FULL_SCALES * b * p.arm_length_m * top
    lim_y = _MAX_FULL_SCALES * 2.0 * p.drag_coeff_nm_s2 * top
    rp = allocation.inverse((0.0, _clamp(tx, lim_rp), _clamp(ty, lim_rp), 0.0), p)
    spread = max(rp) - min(rp)
    if spread > top:
        rp = _shift((0.0, 0.0, 0.0, 0.0), top / spread, rp)
    base = min(max(_clamp(thrust_n, lim_t) / (4.0 * b), -min(rp)), top - max(rp))
    yaw = allocation.inverse((0.0, 0.0, 0.0, _clamp(tz, lim_y)), p)
    room = YAW_THRUST_SHARE * top

    k = 1.0
    lo, hi = _collective_range(rp, yaw, k, base, room, top)
    if lo > hi:  # feasible shares form an interval [0, k_max] (a convex polytope's projection)
        a, z = 0.0, 1.0
        for _ in range(40):
            mid = 0.5 * (a + z)
            lo_m, hi_m = _collective_range(rp, yaw, mid, base, room, top)
            a, z = (mid, z) if lo_m <= hi_m else (a, mid)
        k = a
        lo, hi = _collective_range(rp, yaw, k, base, room, top)
    c = min(max(base, lo), hi)
    d = _shift(rp, k, yaw)
    return MixerOutput((min(max(c + d[0], 0.0), top), min(max(c + d[1], 0.0), top),
                        min(max(c + d[2], 0.0), top), min(max(c + d[3], 0.0), top)), True)
