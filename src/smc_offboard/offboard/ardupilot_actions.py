"""ArduCopter's side of mode switches, take-off and landing for the offboard (no I/O).

MAV_CMD_DO_SET_MODE carries ArduCopter's mode number (param2) with
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED: GUIDED for the flight (ArduCopter arms in it), LAND to land,
BRAKE to hold.

The take-off for the ``position`` output: MAV_CMD_NAV_TAKEOFF in GUIDED, then position,
velocity and acceleration targets.

ArduCopter in GUIDED does not leave the ground on position targets: every GUIDED sub-mode's
run function (``ModeGuided::posvelaccel_control_run``, ``pos_control_run``,
``velaccel_control_run`` in ``ArduCopter/mode_guided.cpp``) starts with
``if (is_disarmed_or_landed()) { make_safe_ground_handling(); return; }``, and
``land_complete`` is cleared only by a take-off. The take-off a companion computer can ask for
is MAV_CMD_NAV_TAKEOFF (``GCS_MAVLINK_Copter::handle_MAV_CMD_NAV_TAKEOFF``: param7 the altitude
in m above home, param3 0 = must navigate), which ``Mode::do_user_takeoff``
(``ArduCopter/takeoff.cpp``) accepts only armed, landed, in a mode with a user take-off
(GUIDED) and to an altitude above the current one; ``ModeGuided::do_user_takeoff_start`` then
climbs in ``SubMode::TakeOff`` (``takeoff_run`` -> ``auto_takeoff.run()``), complete when the
vertical target has made 90 % of the climb and the desired climb rate is under 10 % of
WPNAV_SPEED_UP (``auto_takeoff_run``). Any target sent meanwhile ends the take-off: the
``set_destination_posvelaccel`` / ``set_velaccel`` / ``set_angle`` a target calls switches the
sub-mode (``posvelaccel_control_start`` ...), and an unusable one calls ``init(true)``. So the
offboard sends no target until the climb is done (in lockstep a TIMESYNC request steps the
built-in SITL's clock instead, :func:`lockstep_tick`).

After it, ``GCS_MAVLINK_Copter::handle_message_set_position_target_local_ned`` takes
SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED: ``pos_ignore`` / ``vel_ignore`` /
``acc_ignore`` are true when *any* bit of the X/Y/Z, VX/VY/VZ, AX/AY/AZ group is set; position
and velocity given -> ``set_destination_posvelaccel(pos, vel, accel, use_yaw, yaw, use_yaw_rate,
...)``; FORCE_SET (512) with acceleration is refused (``init(true)``). :data:`POS_VEL_ACC_YAW`,
the mask :func:`~smc_offboard.offboard.outputs.position_setpoint` sends, ignores only the yaw
rate: position, velocity, acceleration and yaw are all flown.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from smc_offboard.offboard.outputs import IGNORE_YAW_RATE
from smc_offboard.wire import flight_modes as fm

#: What the offboard asks for (offboard, land, hold) as ArduCopter's mode.
MODES = {"offboard": "GUIDED", "land": "LAND", "hold": "BRAKE"}

#: MAVLink common.xml MAV_CMD_NAV_TAKEOFF (param7: altitude; ArduCopter: m above home).
MAV_CMD_NAV_TAKEOFF = 22

#: The type_mask of a position + velocity + acceleration + yaw target: only YAW_RATE_IGNORE.
POS_VEL_ACC_YAW = IGNORE_YAW_RATE

#: The climb counts as done within this of the take-off altitude (m) ...
REACHED_M = 0.1
#: ... climbing slower than this share of WPNAV_SPEED_UP (``auto_takeoff_run``'s 10 %).
CLIMB_RATE_SHARE = 0.1
#: WPNAV_SPEED_UP's default (m/s) when it is not read.
WPNAV_SPEED_UP_M_S = 2.5


def set_mode_params(which: str) -> tuple[float, ...]:
    """MAV_CMD_DO_SET_MODE's params for ``which`` (offboard, land, hold)."""
    return (float(fm.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(fm.ARDUCOPTER[MODES[which]]))


def custom_mode_set(p: tuple[float, ...]) -> int:
    """The HEARTBEAT custom_mode an accepted MAV_CMD_DO_SET_MODE with params ``p`` gives."""
    return int(p[1])


def takeoff_params(alt_above_home_m: float) -> tuple[float, ...]:
    """COMMAND_LONG params of MAV_CMD_NAV_TAKEOFF to ``alt_above_home_m``: param3 0 (ArduCopter:
    ``do_user_takeoff(alt, must_navigate = is_zero(param3))``), param7 the altitude."""
    return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, float(alt_above_home_m))


def takeoff_altitude_m(start_height_m: float, minimum_m: float) -> float:
    """The altitude above the take-off point NAV_TAKEOFF asks for: the scenario's start height,
    at least ``minimum_m`` (ArduCopter refuses a take-off to where it already is)."""
    return max(start_height_m, minimum_m)


@dataclass
class NavTakeoff:
    """The climb NAV_TAKEOFF asked for, watched on the autopilot's clock: ``alt_m`` above the
    take-off point, ``started_s`` when it was asked, given up ``timeout_s`` later."""

    alt_m: float
    started_s: float
    timeout_s: float
    speed_up_m_s: float = WPNAV_SPEED_UP_M_S

    def reached(self, height_m: float, climb_m_s: float) -> bool:
        """At the altitude (within :data:`REACHED_M`) and no longer climbing (under
        :data:`CLIMB_RATE_SHARE` of WPNAV_SPEED_UP, as ``auto_takeoff_run`` completes)."""
        return (abs(height_m - self.alt_m) <= REACHED_M
                and abs(climb_m_s) < CLIMB_RATE_SHARE * self.speed_up_m_s)

    def failure(self, t_s: float, height_m: float, climb_m_s: float) -> str | None:
        """Why the flight cannot go on (the climb did not get there in time), or None."""
        if t_s - self.started_s <= self.timeout_s:
            return None
        return (f"MAV_CMD_NAV_TAKEOFF to {self.alt_m:.2f} m was accepted, but the vehicle was at "
                f"{height_m:.2f} m (climbing at {climb_m_s:.2f} m/s) {self.timeout_s:g} s later "
                "(ArduCopter climbs in GUIDED only in its take-off; check the motors, "
                "WPNAV_SPEED_UP and that nothing else sent a target)")


def lockstep_tick(packer: Any, t_s: float) -> Any:
    """A TIMESYNC request (tc1 0, ts1 the time in ns): ArduPilot answers it and changes
    nothing (``GCS_MAVLINK::handle_timesync``); the built-in SITL in lockstep advances its
    clock on it from the client that steps it, as on a target. Sent instead of a target
    during the NAV_TAKEOFF climb, which any target would end."""
    return packer.timesync_encode(0, int(t_s * 1e9))


def needs_nav_takeoff(autopilot: int, output: str | None, takeoff: bool,
                      armed_at_start: bool) -> bool:
    """ArduCopter with the ``position`` output, from the ground: NAV_TAKEOFF first."""
    return (autopilot == fm.MAV_AUTOPILOT_ARDUPILOTMEGA and output == "position" and takeoff
            and not armed_at_start)


__all__ = ["MAV_CMD_NAV_TAKEOFF", "MODES", "POS_VEL_ACC_YAW", "NavTakeoff", "custom_mode_set",
           "lockstep_tick", "needs_nav_takeoff", "set_mode_params", "takeoff_altitude_m",
           "takeoff_params"]
