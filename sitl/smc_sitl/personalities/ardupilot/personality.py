"""ArduCopter as this SITL plays it (``smc-sitl --autopilot ardupilot``): ArduPilot master of
2025-05-02 ("ArduCopter V4.7.0-dev (bab1606c)", the firmware of the shared log
``arducopter-sitl-smc-offboard-rates-s1``) behind the same plant: its identity, mode table and
HEARTBEAT flags, the setpoints it takes, its return to launch.

Sources (ArduPilot): ``ArduCopter/mode.h`` (mode numbers, :data:`smc_offboard.wire.flight_modes.
ARDUCOPTER`), ``GCS_MAVLink_Copter.cpp`` (``base_mode``: GUIDED_ENABLED while the horizontal
position controller runs; ``capabilities``), ``GCS_Common.cpp`` (AUTOPILOT_VERSION ``major << 24
| minor << 16 | patch << 8 | type``). The commander's internal modes are PX4 main / sub tuples;
ArduCopter's map onto them (:data:`MODES`) so that the shared commander, navigator and flight
control keep working. The rest of ArduCopter is in this package: :mod:`.params`,
:mod:`.commander`, :mod:`.flight`, :mod:`.service`, composed by :mod:`.sitl`.
"""

from __future__ import annotations

import math
from typing import Any

from smc_offboard.wire import flight_modes as fm
from smc_sitl.autopilot import AutoSub, MainMode
from smc_sitl.mission import MissionItem
from smc_sitl.navigator import Leg
from smc_sitl.personalities import px4 as _px4
from smc_sitl.personalities.traits import ExtraParam, Identity
from smc_sitl.setpoints import ActuatorSetpoint, AttitudeSetpoint, Setpoint

NAN = math.nan
Mode = tuple[MainMode, AutoSub]

#: ArduCopter V4.7.0-dev (bab1606c): the shared log's firmware.
VERSION = (4, 7, 0)
GIT_HASH = b"bab1606c"
FIRMWARE_VERSION_TYPE_DEV = 0
FIRMWARE_STRING = "ArduCopter V4.7.0-dev (bab1606c)"
#: GCS_MAVLINK_Copter::capabilities() | GCS_MAVLINK::capabilities(): MISSION_FLOAT, PARAM_FLOAT,
#: MISSION_INT, COMMAND_INT, FTP, SET_ATTITUDE_TARGET, SET_POSITION_TARGET_LOCAL_NED / GLOBAL_INT,
#: TERRAIN (TERRAIN_ENABLE 1), FLIGHT_TERMINATION, COMPASS_CALIBRATION, MAVLINK2, MISSION_FENCE,
#: MISSION_RALLY = 0xFBEF (as ArduCopter 4.2.3 reports it in the shared KocurMaros tlog); no
#: SET_ACTUATOR_TARGET (1024) and no PARAM_ENCODE_BYTEWISE (16).
CAPABILITIES = 0xFBEF
MAV_AUTOPILOT_ARDUPILOTMEGA = 3

# MAV_MODE_FLAG
CUSTOM_MODE_ENABLED, GUIDED_ENABLED, STABILIZE_ENABLED = 1, 8, 16
MANUAL_INPUT_ENABLED, SAFETY_ARMED = 64, 128
MAV_STATE_BOOT = 1

N = fm.ARDUCOPTER
#: ArduCopter mode number -> the internal mode it is flown as.
MODES: dict[int, Mode] = {
    N["STABILIZE"]: (MainMode.MANUAL, AutoSub.NONE),
    N["ALT_HOLD"]: (MainMode.ALTCTL, AutoSub.NONE),
    N["GUIDED"]: (MainMode.OFFBOARD, AutoSub.NONE),
    N["LOITER"]: (MainMode.POSCTL, AutoSub.NONE),
    N["RTL"]: (MainMode.AUTO, AutoSub.RTL),
    N["LAND"]: (MainMode.AUTO, AutoSub.LAND),
    N["GUIDED_NOGPS"]: (MainMode.STABILIZED, AutoSub.NONE),
    N["BRAKE"]: (MainMode.AUTO, AutoSub.LOITER),
}
#: GUIDED's NAV_TAKEOFF (ModeGuided SubMode::TakeOff): still GUIDED on the wire.
GUIDED_TAKEOFF: Mode = (MainMode.AUTO, AutoSub.TAKEOFF)
GUIDED: Mode = MODES[N["GUIDED"]]
GUIDED_NOGPS: Mode = MODES[N["GUIDED_NOGPS"]]
LAND: Mode = MODES[N["LAND"]]
RTL: Mode = MODES[N["RTL"]]
#: BRAKE (``mode_brake.cpp``): stop and hold the position and the altitude, no pilot input.
BRAKE: Mode = MODES[N["BRAKE"]]
NUMBERS: dict[Mode, int] = {m: n for n, m in MODES.items()} | {GUIDED_TAKEOFF: N["GUIDED"]}
#: ArduCopter's Mode::name().
NAMES = {0: "STABILIZE", 2: "ALT_HOLD", 4: "GUIDED", 5: "LOITER", 6: "RTL", 9: "LAND",
         17: "BRAKE", 20: "GUIDED_NoGPS"}
#: Modes that need a position estimate (Mode::requires_GPS()).
NEEDS_POSITION = frozenset({GUIDED, GUIDED_TAKEOFF, MODES[N["LOITER"]], RTL, BRAKE})
#: Modes ArduCopter will not arm in (allows_arming() false).
NOT_ARMABLE = frozenset({LAND, RTL})
#: Modes in which the guided targets are taken (Mode::in_guided_mode()).
GUIDED_MODES = frozenset({GUIDED, GUIDED_TAKEOFF, GUIDED_NOGPS})
#: Modes that land and disarm at touch-down.
LANDING_MODES = frozenset({LAND, RTL})

#: GUID_OPTIONS bit 3: SET_ATTITUDE_TARGET's thrust is thrust, not a climb-rate stick.
GUID_THRUST_AS_THRUST = 8


class ArduCopter:
    """ArduCopter's identity, mode table and HEARTBEAT flags (the interface of
    :class:`smc_sitl.personalities.px4.PX4`)."""

    autopilot = MAV_AUTOPILOT_ARDUPILOTMEGA
    takes_actuator_controls = False
    health_checks = False
    version = ".".join(map(str, VERSION))

    @property
    def identity(self) -> Identity:
        major, minor, patch = VERSION
        return Identity(self.autopilot, _px4.encode_version(major, minor, patch,
                                                            FIRMWARE_VERSION_TYPE_DEV),
                        CAPABILITIES, FIRMWARE_STRING, GIT_HASH)

    def mode_name(self, mode: Mode) -> str:
        n = NUMBERS.get(mode)
        return NAMES.get(n, f"Mode({n})") if n is not None else str(mode)

    def custom_mode(self, mode: Mode) -> int:
        return NUMBERS.get(mode, 0)

    def requested_mode(self, number: int, _sub: int = 0) -> Mode | None:
        return MODES.get(number)

    def supported(self, mode: Mode) -> bool:
        return mode in NUMBERS

    def base_mode(self, mode: Mode, armed: bool, setpoint: Setpoint | None) -> int:
        """``GCS_MAVLINK_Copter::base_mode``: STABILIZE | MANUAL_INPUT | CUSTOM_MODE always,
        SAFETY_ARMED when armed, GUIDED_ENABLED while the horizontal position controller runs
        (``pos_control->NE_is_active()``: armed in LOITER, RTL, LAND, GUIDED take-off, GUIDED
        holding or on a position / velocity target; not on an attitude target). The shared
        log: 81 disarmed, 217 armed in LAND, 209 armed in GUIDED on SET_ATTITUDE_TARGET."""
        flags = STABILIZE_ENABLED | MANUAL_INPUT_ENABLED | CUSTOM_MODE_ENABLED
        if armed:
            flags |= SAFETY_ARMED
            ne = mode in (RTL, LAND, GUIDED_TAKEOFF, MODES[N["LOITER"]]) or (
                mode == GUIDED and not isinstance(setpoint, AttitudeSetpoint))
            if ne:
                flags |= GUIDED_ENABLED
        return flags

    @staticmethod
    def offboard_available(t: float, last_setpoint_t: float | None, loss_t: float) -> bool:
        """No PX4-style setpoint-stream rule: GUIDED is there whenever the EKF allows it."""
        return True

    def accepts(self, sp: Setpoint) -> bool:
        return not isinstance(sp, ActuatorSetpoint)

    def loss_mode(self, value: int) -> tuple[Mode, str]:
        """ArduCopter has no offboard-loss failsafe (GUID_TIMEOUT holds instead)."""
        return GUIDED, "holding"

    @staticmethod
    def command_for_us(command: int, target_system: int, target_component: int, sysid: int,
                       compid: int) -> bool:
        """MAVLink routing: to this system (or broadcast) and this component (or all)."""
        return target_system in (0, sysid) and target_component in (0, compid)

    def extra_params(self, hover_throttle: float) -> list[ExtraParam]:
        return []

    def validate_item(self, item: MissionItem) -> int:
        return _px4.PX4().validate_item(item)

    def mission_legs(self, *args: Any, **kw: Any) -> list[Leg]:
        return _px4.PX4().mission_legs(*args, **kw)

    def rtl_legs_from(self, alt_now: float | None, speeds: _px4.NavSpeeds,
                      tag: int | None = None) -> list[Leg]:
        """``ModeRTL``: climb to RTL_ALT (or stay higher), home at RTL_SPEED / WPNAV_SPEED,
        hover RTL_LOIT_TIME, then land (RTL_ALT_FINAL 0) or descend to RTL_ALT_FINAL and
        stay. (No cone, no terrain, no intermediate stops.)"""
        ret = speeds.rtl_return_alt if alt_now is None else max(speeds.rtl_return_alt, alt_now)
        legs = [Leg("goto", (NAN, NAN, ret), speeds.cruise, climb_m_s=speeds.up,
                    sink_m_s=speeds.down, accept_m=speeds.accept),
                Leg("goto", (0.0, 0.0, NAN), speeds.cruise, accept_m=speeds.accept)]
        if speeds.rtl_land_delay > 0.0:
            legs.append(Leg("loiter", hold_s=speeds.rtl_land_delay))
        if speeds.rtl_descend_alt > 0.0:
            legs += [Leg("goto", (0.0, 0.0, speeds.rtl_descend_alt), speeds.cruise,
                         climb_m_s=speeds.up, sink_m_s=speeds.down, accept_m=speeds.accept),
                     Leg("loiter", hold_s=-1.0)]
        else:
            legs.append(Leg("land", (0.0, 0.0, NAN), speeds.land, tag=tag,
                            sink_m_s=speeds.land))
        return legs
