"""One telemetry snapshot of the vehicle, in MAVLink's frames (NED/FRD), built through
:mod:`smc_offboard.frames`; the codec turns it into messages. Pure values, no I/O."""

from __future__ import annotations

import math
from dataclasses import dataclass

from smc_offboard import frames
from smc_offboard.types import Vec3, Vec4, VehicleState
from smc_sitl.flight import AttitudeTarget


@dataclass(frozen=True, slots=True)
class Telemetry:
    time_boot_us: int
    pos_ned_m: Vec3
    vel_ned_m_s: Vec3
    euler_ned_rad: Vec3
    q_ned_frd: frames.Quat
    rates_frd_rad_s: Vec3
    accel_frd_m_s2: Vec3
    motor_outputs: Vec4
    target_q_ned_frd: frames.Quat
    target_rates_frd_rad_s: Vec3
    target_thrust: float
    base_mode: int
    custom_mode: int
    system_status: int
    landed_state: int
    battery_v: float
    battery_a: float
    battery_remaining_pct: int
    battery_consumed_mah: float
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    home_lat_deg: float
    home_lon_deg: float
    home_alt_m: float
    rx_errors: int


#: MAV_LANDED_STATE
LANDED_ON_GROUND, LANDED_IN_AIR, LANDED_TAKEOFF, LANDED_LANDING = 1, 2, 3, 4


def snapshot(time_boot_us: int, s: VehicleState, specific_force_flu: Vec3, motor_outputs: Vec4,
             target: AttitudeTarget, base_mode: int, custom_mode: int, system_status: int,
             landed_state: int, battery: tuple[float, float, int, float],
             home: tuple[float, float, float], rx_errors: int) -> Telemetry:
    """Telemetry of state ``s`` (ENU/FLU) at ``time_boot_us``; ``motor_outputs`` in 0..1."""
    pos = frames.enu_to_ned(s.pos_enu_m)
    lat, lon, alt = frames.ned_to_geodetic(pos, *home)
    q_tgt = frames.quat_enu_to_ned(target.q_enu_flu)
    return Telemetry(
        time_boot_us, pos, frames.enu_to_ned(s.vel_enu_m_s), frames.euler_enu_to_ned(s.euler_rad),
        frames.quat_enu_to_ned(frames.quat_from_euler(s.euler_rad)),
        frames.flu_to_frd(s.rates_flu_rad_s), frames.flu_to_frd(specific_force_flu),
        motor_outputs, q_tgt if q_tgt[0] >= 0.0 else tuple(-c for c in q_tgt),  # type: ignore
        frames.flu_to_frd(target.rates_flu_rad_s), target.thrust, base_mode, custom_mode,
        system_status, landed_state, *battery, lat, lon, alt, *home, rx_errors)


def battery_state(v_full: float, capacity_mah: float, consumed_mah: float, current_a: float) -> (
        tuple[float, float, int, float]):
    """(voltage, current, remaining %, consumed mAh): voltage sags linearly to 80 % when empty."""
    frac = max(0.0, 1.0 - consumed_mah / capacity_mah)
    return (v_full * (0.8 + 0.2 * frac), current_a, int(math.floor(100.0 * frac + 0.5)),
            consumed_mah)
