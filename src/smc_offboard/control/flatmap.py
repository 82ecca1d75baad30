"""x-y position loop and the flat mapping to phi_ref, theta_ref (paper ref. [30]; errata).

``a = p''_ref - kd e' - kp e`` in x and y, ``a_z = z''_ref`` (the altitude channel has its own
sliding law), then with the measured yaw psi

    theta_ref = atan2(a_x cos psi + a_y sin psi, a_z + g)
    phi_ref   = atan2((a_x sin psi - a_y cos psi) cos theta_ref, a_z + g)

which is R(phi, theta, psi) e_z = (a + g e_z) / |a + g e_z| solved for phi, theta. Both angles
are clamped to +-max_tilt and passed through a 2nd-order command filter that also gives their
first and second derivatives for the attitude laws (41)-(45).
"""

from __future__ import annotations

import math

from smc_offboard.control.filters import CommandFilter
from smc_offboard.core.params import PositionLoopParams
from smc_offboard.core.types import Reference, VehicleState


def flat_attitude(ax: float, ay: float, az: float, psi: float, g: float) -> tuple[float, float]:
    """(phi, theta) that point body +z along a + g e_z, for yaw psi."""
    sp, cp = math.sin(psi), math.cos(psi)
    theta = math.atan2(ax * cp + ay * sp, az + g)
    phi = math.atan2((ax * sp - ay * cp) * math.cos(theta), az + g)
    return phi, theta


def desired_tilt(p: PositionLoopParams, g: float, s: VehicleState, r: Reference) -> tuple[
        float, float]:
    """(phi, theta) of the x-y loop's acceleration, clamped to +-max_tilt, before the command
    filters (attribute access only: the compiled loop passes a named tuple of ``p``'s fields)."""
    ax = (r.acc_enu_m_s2[0] - p.kd_xy_1_s * (s.vel_enu_m_s[0] - r.vel_enu_m_s[0])
          - p.kp_xy_1_s2 * (s.pos_enu_m[0] - r.pos_enu_m[0]))
    ay = (r.acc_enu_m_s2[1] - p.kd_xy_1_s * (s.vel_enu_m_s[1] - r.vel_enu_m_s[1])
          - p.kp_xy_1_s2 * (s.pos_enu_m[1] - r.pos_enu_m[1]))
    phi, theta = flat_attitude(ax, ay, r.acc_enu_m_s2[2], s.euler_rad[2], g)
    lim = p.max_tilt_rad
    return min(max(phi, -lim), lim), min(max(theta, -lim), lim)


class PositionLoop:
    """Desired tilt (phi_ref, theta_ref) and its derivatives from the x-y tracking error."""

    def __init__(self, p: PositionLoopParams, gravity_m_s2: float) -> None:
        self.p = p
        self.g = gravity_m_s2
        self.phi_filter = CommandFilter(p.filter_omega_rad_s, p.filter_zeta)
        self.theta_filter = CommandFilter(p.filter_omega_rad_s, p.filter_zeta)

    def reset(self) -> None:
        self.phi_filter.reset(None)
        self.theta_filter.reset(None)

    def update(self, s: VehicleState, r: Reference, dt: float) -> tuple[
            tuple[float, float, float], tuple[float, float, float]]:
        """((phi, phi', phi''), (theta, theta', theta'')) references."""
        phi, theta = desired_tilt(self.p, self.g, s, r)
        return self.phi_filter.update(phi, dt), self.theta_filter.update(theta, dt)
