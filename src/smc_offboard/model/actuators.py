"""Actuator models between a controller's command and the plant's input.

* :class:`IdealActuator` applies (T, tau) as commanded, unsaturated: the paper's setting.
* :class:`MotorActuator` mixes with saturation (:mod:`.mixer`) and, if the vehicle's
  ``motor_time_constant_s`` > 0, lags each rotor speed by a first-order filter, stepped exactly.

Both allocate with ``vehicle`` (the model the autopilot's mixer is configured with); the rotors
turn into forces with ``real`` (default: the same vehicle), so a thrust-coefficient error or a
different motor lag of the real airframe (:mod:`smc_offboard.conditions`) acts where it would.
"""

from __future__ import annotations

import math

from smc_offboard.core.params import VehicleParams
from smc_offboard.core.types import Command, Vec4
from smc_offboard.model import allocation
from smc_offboard.model.dynamics import PlantInput
from smc_offboard.model.mixer import mix_finite, require_finite


def ideal_input(thrust_n: float, tx: float, ty: float, tz: float, vehicle: VehicleParams,
                real: VehicleParams, mismatch: bool, top: float) -> tuple[PlantInput, bool, Vec4]:
    """(plant input, saturated, Omega^2) of :class:`IdealActuator`: Omega^2 = A^-1 u with
    ``vehicle``; the plant gets u itself, or with ``mismatch`` what ``real``'s rotors make of
    that Omega^2; saturated when an Omega^2 leaves [0, ``top``]."""
    sq = allocation.inverse((thrust_n, tx, ty, tz), vehicle)
    saturated = min(sq) < 0.0 or max(sq) > top
    wg = allocation.rotor_speed_sum(sq)
    if mismatch:
        ft, fx, fy, fz = allocation.forward(sq, real)
        return PlantInput(ft, fx, fy, fz, wg), saturated, sq
    return PlantInput(thrust_n, tx, ty, tz, wg), saturated, sq


class IdealActuator:
    """(T, tau) straight to the plant; W_G from A^-1 u. ``saturated`` says the motors could not."""

    name = "ideal"

    def __init__(self, vehicle: VehicleParams, real: VehicleParams | None = None) -> None:
        self.vehicle = vehicle
        self.real = None if real is None or real == vehicle else real
        self.top = vehicle.omega_max_rad_s**2
        self.saturated = False
        self.omega_sq: Vec4 = (0.0, 0.0, 0.0, 0.0)

    def reset(self, omega_sq: Vec4) -> None:
        self.omega_sq = omega_sq
        self.saturated = False

    def apply(self, cmd: Command, dt: float) -> PlantInput:
        tx, ty, tz = cmd.torque_flu_nm
        real = self.real
        u, self.saturated, self.omega_sq = ideal_input(
            cmd.thrust_n, tx, ty, tz, self.vehicle, self.vehicle if real is None else real,
            real is not None, self.top)
        return u


def motor_input(thrust_n: float, tx: float, ty: float, tz: float, vehicle: VehicleParams,
                real: VehicleParams, omega: Vec4, dt: float) -> tuple[
                    PlantInput, bool, Vec4, Vec4]:
    """(plant input, saturated, rotor speeds, Omega^2) of :class:`MotorActuator` after ``dt``
    from rotor speeds ``omega``, for a finite command: mixed with ``vehicle``, each speed
    lagged by ``real``'s motor time constant (exactly, for a target held over dt), the forces
    ``real``'s."""
    m = mix_finite(thrust_n, tx, ty, tz, vehicle)
    s1, s2, s3, s4 = m.omega_sq
    target = (math.sqrt(s1), math.sqrt(s2), math.sqrt(s3), math.sqrt(s4))
    tau = real.motor_time_constant_s
    if tau > 0.0:
        a = math.exp(-dt / tau)
        w1, w2, w3, w4 = (target[0] + (omega[0] - target[0]) * a,
                          target[1] + (omega[1] - target[1]) * a,
                          target[2] + (omega[2] - target[2]) * a,
                          target[3] + (omega[3] - target[3]) * a)
    else:
        w1, w2, w3, w4 = target
    sq = (w1 * w1, w2 * w2, w3 * w3, w4 * w4)
    t, ax, ay, az = allocation.forward(sq, real)
    return PlantInput(t, ax, ay, az, -w1 + w2 - w3 + w4), m.saturated, (w1, w2, w3, w4), sq


class MotorActuator:
    """Mixer with 0 <= Omega^2 <= Omega_max^2, optional first-order lag on each Omega_i."""

    name = "motors"

    def __init__(self, vehicle: VehicleParams, real: VehicleParams | None = None) -> None:
        self.vehicle = vehicle
        self.real = vehicle if real is None else real
        self.saturated = False
        self.omega_sq: Vec4 = (0.0, 0.0, 0.0, 0.0)
        self.omega: Vec4 = (0.0, 0.0, 0.0, 0.0)

    def reset(self, omega_sq: Vec4) -> None:
        """Start with the rotors at ``omega_sq`` (e.g. hover)."""
        self.omega_sq = omega_sq
        s1, s2, s3, s4 = (math.sqrt(max(s, 0.0)) for s in omega_sq)
        self.omega = (s1, s2, s3, s4)
        self.saturated = False

    def apply(self, cmd: Command, dt: float) -> PlantInput:
        tx, ty, tz = cmd.torque_flu_nm
        require_finite(cmd.thrust_n, tx, ty, tz)
        u, self.saturated, self.omega, self.omega_sq = motor_input(
            cmd.thrust_n, tx, ty, tz, self.vehicle, self.real, self.omega, dt)
        return u


Actuator = IdealActuator | MotorActuator


def make_actuator(name: str, vehicle: VehicleParams, real: VehicleParams | None = None) -> (
        Actuator):
    if name == "ideal":
        return IdealActuator(vehicle, real)
    if name == "motors":
        return MotorActuator(vehicle, real)
    raise ValueError(f"unknown actuator {name!r} (ideal or motors)")
