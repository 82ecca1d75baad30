"""Flight-mode encodings on the wire: PX4's custom_mode and ArduCopter's mode numbers.

PX4 (``px4_custom_mode.h``): ``custom_mode = (main << 16) | (sub << 24)``; HEARTBEAT
``base_mode`` always has MAV_MODE_FLAG_CUSTOM_MODE_ENABLED (1), plus SAFETY_ARMED (128) while
armed. ArduPilot Copter puts its mode number straight into ``custom_mode``.
"""

from __future__ import annotations

MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128

PX4_MAIN = {"MANUAL": 1, "ALTCTL": 2, "POSCTL": 3, "AUTO": 4, "ACRO": 5, "OFFBOARD": 6,
            "STABILIZED": 7}
PX4_AUTO_SUB = {"READY": 1, "TAKEOFF": 2, "LOITER": 3, "MISSION": 4, "RTL": 5, "LAND": 6}
ARDUCOPTER = {"STABILIZE": 0, "ACRO": 1, "ALT_HOLD": 2, "AUTO": 3, "GUIDED": 4, "LOITER": 5,
              "RTL": 6, "CIRCLE": 7, "LAND": 9, "POSHOLD": 16, "BRAKE": 17, "GUIDED_NOGPS": 20}

_PX4_MAIN_NAMES = {v: k for k, v in PX4_MAIN.items()}
_PX4_SUB_NAMES = {v: k for k, v in PX4_AUTO_SUB.items()}
_ARDUCOPTER_NAMES = {v: k for k, v in ARDUCOPTER.items()}


def px4_custom_mode(main: int, sub: int = 0) -> int:
    return (main << 16) | (sub << 24)


def px4_split(custom_mode: int) -> tuple[int, int]:
    """(main, sub) of a PX4 custom_mode."""
    return (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF


def px4_mode_name(custom_mode: int) -> str:
    """``POSCTL``, ``AUTO.LOITER``, ``OFFBOARD``...; unknown numbers as ``MODE(main.sub)``."""
    main, sub = px4_split(custom_mode)
    name = _PX4_MAIN_NAMES.get(main)
    if name is None:
        return f"MODE({main}.{sub})"
    if main == PX4_MAIN["AUTO"]:
        return f"AUTO.{_PX4_SUB_NAMES.get(sub, str(sub))}"
    return name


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
        return px4_split(custom_mode)[0] == PX4_MAIN["OFFBOARD"]
    if autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA:
        return custom_mode in (ARDUCOPTER["GUIDED"], ARDUCOPTER["GUIDED_NOGPS"])
    return False
