"""SET_ACTUATOR_CONTROL_TARGET group 0 <-> (T, tau): the one normalisation both sides use.

PX4's group 0 carries ``controls[0..3] = (roll, pitch, yaw, throttle)``: torques about the FRD
body axes in [-1, 1] and collective thrust in [0, 1]. Full scale comes from the vehicle's
``l, b, d, Omega_max`` (``params/vehicle.yaml``, eqs 1-5, "+" layout of :mod:`allocation`):

* thrust     ``T_fs = 4 b Omega_max^2``   (all four rotors at full speed);
* roll/pitch ``tau_fs = l b Omega_max^2``  (one rotor of the axis at full speed, the other at 0);
* yaw        ``tau_z_fs = 2 d Omega_max^2`` (both rotors of one spin direction at full speed).

So ``throttle = T / T_fs`` and ``(roll, pitch, yaw) = tau_frd / fs``, with ``tau_frd`` the FLU
torque through :func:`smc_offboard.core.frames.flu_to_frd`. Values are clipped to their ranges; a
demand beyond full scale is then shaped by the mixer's saturation like any other.
"""

from __future__ import annotations

from dataclasses import dataclass

from smc_offboard.core.frames import flu_to_frd, frd_to_flu
from smc_offboard.core.params import VehicleParams
from smc_offboard.core.types import Command, Vec4


@dataclass(frozen=True, slots=True)
class FullScale:
    """Full-scale thrust (N) and torques about body x, y, z (N m)."""

    thrust_n: float
    torque_xy_nm: float
    torque_z_nm: float

    @classmethod
    def of(cls, p: VehicleParams) -> FullScale:
        w2 = p.omega_max_rad_s * p.omega_max_rad_s
        return cls(4.0 * p.thrust_coeff_n_s2 * w2, p.arm_length_m * p.thrust_coeff_n_s2 * w2,
                   2.0 * p.drag_coeff_nm_s2 * w2)


def _clip(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else hi if v > hi else v


def normalise(cmd: Command, fs: FullScale) -> Vec4:
    """(T, tau_FLU) -> group-0 controls ``(roll, pitch, yaw, throttle)``, clipped."""
    r, p, y = flu_to_frd(cmd.torque_flu_nm)
    return (_clip(r / fs.torque_xy_nm, -1.0, 1.0), _clip(p / fs.torque_xy_nm, -1.0, 1.0),
            _clip(y / fs.torque_z_nm, -1.0, 1.0), _clip(cmd.thrust_n / fs.thrust_n, 0.0, 1.0))


def denormalise(controls: Vec4, fs: FullScale) -> Command:
    """Group-0 controls ``(roll, pitch, yaw, throttle)`` (clipped) -> (T, tau_FLU)."""
    r, p, y, t = controls
    frd = (_clip(r, -1.0, 1.0) * fs.torque_xy_nm, _clip(p, -1.0, 1.0) * fs.torque_xy_nm,
           _clip(y, -1.0, 1.0) * fs.torque_z_nm)
    return Command(_clip(t, 0.0, 1.0) * fs.thrust_n, frd_to_flu(frd))
