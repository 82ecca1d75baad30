"""Flight-mode encodings on the wire: PX4's custom_mode and ArduCopter's mode numbers.

PX4 (``px4_custom_mode.h``): ``custom_mode = (main << 16) | (sub << 24)``; HEARTBEAT
``base_mode`` always has MAV_MODE_FLAG_CUSTOM_MODE_ENABLED (1), plus SAFETY_ARMED (128) while
armed. ArduPilot Copter puts its mode number straight into ``custom_mode``.
"""

from __future__ import annotations

from enum import IntEnum

MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128


class PX4Main(IntEnum):
    """PX4 main modes (``px4_custom_mode.h``)."""

    MANUAL = 1
    ALTCTL = 2
    POSCTL = 3
    AUTO = 4
    ACRO = 5
    OFFBOARD = 6
    STABILIZED = 7


class PX4AutoSub(IntEnum):
    """PX4 AUTO sub modes; NONE for the other main modes."""

    NONE = 0
    READY = 1
    TAKEOFF = 2
    LOITER = 3
    MISSION = 4
    RTL = 5
    LAND = 6


ARDUCOPTER = {"STABILIZE": 0, "ACRO": 1, "ALT_HOLD": 2, "AUTO": 3, "GUIDED": 4, "LOITER": 5,
              "RTL": 6, "CIRCLE": 7, "LAND": 9, "POSHOLD": 16, "BRAKE": 17, "GUIDED_NOGPS": 20}

_ARDUCOPTER_NAMES = {v: k for k, v in ARDUCOPTER.items()}


def px4_custom_mode(main: int, sub: int = 0) -> int:
    return (main << 16) | (sub << 24)


def px4_split(custom_mode: int) -> tuple[int, int]:
    """(main, sub) of a PX4 custom_mode."""
    return (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF


def px4_mode_name(custom_mode: int) -> str:
    """``POSCTL``, ``AUTO.LOITER``, ``OFFBOARD``...; unknown numbers as ``MODE(main.sub)``."""
    main, sub = px4_split(custom_mode)
    try:
        name = PX4Main(main).name
    except ValueError:
        return f"MODE({main}.{sub})"
    if main != PX4Main.AUTO:
        return name
    try:
        return f"AUTO.{PX4AutoSub(sub).name}"
    except ValueError:
        return f"AUTO.{sub}"


def mode_name(autopilot: int, custom_mode: int) -> str:
    """The mode name a ground station would show for a HEARTBEAT."""
    if autopilot == MAV_AUTOPILOT_PX4:
        return px4_mode_name(custom_mode)
    if autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA:
        return _ARDUCOPTER_NAMES.get(custom_mode, f"MODE({custom_mode})")
    return f"MODE({custom_mode})"


def is_offboard(autopilot: int, custom_mode: int) -> bool:
    """True in PX4 OFFBOARD or ArduCopter GUIDED / GUIDED_NOGPS (companion-computer control)."""
    if autopilot == MAV_AUTOPILOT_PX4:
        return px4_split(custom_mode)[0] == PX4Main.OFFBOARD
    if autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA:
        return custom_mode in (ARDUCOPTER["GUIDED"], ARDUCOPTER["GUIDED_NOGPS"])
    return False
