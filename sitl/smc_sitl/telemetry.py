"""One telemetry snapshot of the vehicle, in MAVLink's frames (NED/FRD), built through
:mod:`smc_offboard.core.frames`; the codec turns it into messages. Pure values, no I/O.

Derived fields are computed on first use and cached: at 1 kHz lockstep most steps send only
ATTITUDE, which needs the Euler angles and rates alone.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, Generic, TypeVar

from smc_offboard.core import frames
from smc_offboard.core.types import Vec3, Vec4
from smc_offboard.model.dynamics import State, to_vehicle_state
from smc_sitl.flight import AttitudeTarget, PositionTarget

T = TypeVar("T")


class _lazy(Generic[T]):  # noqa: N801 - used as a decorator, like functools.cached_property
    """Computed on first access, then a plain instance attribute (no lock, unlike
    functools.cached_property in Python 3.11, which costs microseconds per message)."""

    def __init__(self, f: Callable[[Any], T]) -> None:
        self.f, self.name = f, f.__name__

    def __get__(self, obj: Any, cls: type | None = None) -> T:
        value = self.f(obj)
        obj.__dict__[self.name] = value
        return value


#: MAV_LANDED_STATE
LANDED_ON_GROUND, LANDED_IN_AIR, LANDED_TAKEOFF, LANDED_LANDING = 1, 2, 3, 4


class Telemetry:
    """The vehicle at ``time_boot_us``: plant state ``x`` (ENU/FLU), status and battery.

    ``x`` is the autopilot's estimate sampled at ``time_boot_us`` (under conditions older than
    the clock, ``now_us``), or the true state for the ground-truth stream; ``wind_ned_m_s`` is
    the true wind (for the airspeed of HIL_STATE_QUATERNION)."""

    def __init__(self, time_boot_us: int, x: State, specific_force_flu: Vec3,
                 motor_outputs: Vec4, target: AttitudeTarget, base_mode: int, custom_mode: int,
                 system_status: int, landed_state: int, battery: tuple[float, float, int, float],
                 home: tuple[float, float, float], rx_errors: int, prearm_ok: bool,
                 now_us: int | None = None,
                 wind_ned_m_s: Vec3 = (0.0, 0.0, 0.0), *,
                 pos_target: PositionTarget | None = None, sensors_unhealthy: int = 0,
                 battery_charge_state: int = 1, lpos_z_offset_m: float = 0.0,
                 home_position: tuple[float, float, float, float, float, float] | None = None,
                 command: Vec4 = (0.0, 0.0, 0.0, 0.0)) -> None:
        self.time_boot_us = time_boot_us
        self.now_us = time_boot_us if now_us is None else now_us
        self.wind_ned_m_s = wind_ned_m_s
        self._x = x
        self._f = specific_force_flu
        self.motor_outputs = motor_outputs
        self._target = target
        self.base_mode, self.custom_mode, self.system_status = base_mode, custom_mode, system_status
        self.landed_state = landed_state
        (self.battery_v, self.battery_a, self.battery_remaining_pct,
         self.battery_consumed_mah) = battery
        self.home_lat_deg, self.home_lon_deg, self.home_alt_m = home
        self.rx_errors = rx_errors
        self.prearm_ok = prearm_ok
        #: POSITION_TARGET_LOCAL_NED's content: what the position loop aims at (None: no
        #: position loop runs).
        self.pos_target = pos_target
        #: MAV_SYS_STATUS_SENSOR bits reported unhealthy (an uncalibrated sensor).
        self.sensors_unhealthy = sensors_unhealthy
        #: MAV_BATTERY_CHARGE_STATE (1 OK, 2 low, 3 critical, 4 emergency).
        self.battery_charge_state = battery_charge_state
        #: Where the estimator's local z origin is (PX4 1.14+ SIH: not the ground): the local
        #: position (and the AMSL altitude derived from it) is the state's, z shifted by this.
        self.lpos_z_offset_m = lpos_z_offset_m
        #: HOME_POSITION: lat, lon (deg), alt AMSL (m), local x, y, z NED (m); None: the origin.
        self.home_position = home_position or (*home, 0.0, 0.0, 0.0)
        #: The rate loop's output, the mixer's input (PX4's actuator_controls group 0): roll,
        #: pitch, yaw torque FRD in -1..1 and throttle 0..1
        #: (:func:`smc_offboard.autopilots.normalisation.normalise`).
        self.command = command

    @_lazy
    def euler_ned_rad(self) -> Vec3:
        return frames.euler_enu_to_ned((self._x[9], self._x[10], self._x[11]))

    @_lazy
    def rates_frd_rad_s(self) -> Vec3:
        return frames.flu_to_frd((self._x[6], self._x[7], self._x[8]))

    @_lazy
    def pos_ned_m(self) -> Vec3:
        n, e, d = frames.enu_to_ned((self._x[0], self._x[1], self._x[2]))
        return (n, e, d + self.lpos_z_offset_m) if self.lpos_z_offset_m else (n, e, d)

    @property
    def relative_alt_m(self) -> float:
        """Height above home (GLOBAL_POSITION_INT.relative_alt): home's local z minus ours."""
        return self.home_position[5] - self.pos_ned_m[2]

    @_lazy
    def vel_ned_m_s(self) -> Vec3:
        return frames.enu_to_ned(to_vehicle_state(0.0, self._x).vel_enu_m_s)

    @_lazy
    def q_ned_frd(self) -> frames.Quat:
        return frames.quat_enu_to_ned(frames.quat_from_euler((self._x[9], self._x[10],
                                                              self._x[11])))

    @_lazy
    def accel_frd_m_s2(self) -> Vec3:
        return frames.flu_to_frd(self._f)

    @_lazy
    def target_q_ned_frd(self) -> frames.Quat:
        q = frames.quat_enu_to_ned(self._target.q_enu_flu)
        return q if q[0] >= 0.0 else (-q[0], -q[1], -q[2], -q[3])

    @_lazy
    def target_rates_frd_rad_s(self) -> Vec3:
        return frames.flu_to_frd(self._target.rates_flu_rad_s)

    @property
    def target_thrust(self) -> float:
        return self._target.thrust

    @_lazy
    def _geodetic(self) -> tuple[float, float, float]:
        return frames.ned_to_geodetic(self.pos_ned_m, self.home_lat_deg, self.home_lon_deg,
                                      self.home_alt_m)

    @property
    def lat_deg(self) -> float:
        return self._geodetic[0]

    @property
    def lon_deg(self) -> float:
        return self._geodetic[1]

    @property
    def alt_amsl_m(self) -> float:
        return self._geodetic[2]


def battery_state(v_full: float, capacity_mah: float, consumed_mah: float, current_a: float) -> (
        tuple[float, float, int, float]):
    """(voltage, current, remaining %, consumed mAh): voltage sags linearly to 80 % when empty."""
    frac = max(0.0, 1.0 - consumed_mah / capacity_mah)
    return (v_full * (0.8 + 0.2 * frac), current_a, int(math.floor(100.0 * frac + 0.5)),
            consumed_mah)
