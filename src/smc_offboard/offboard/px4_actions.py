"""PX4's side of arming, mode switches and landing for the offboard (no I/O).

MAV_CMD_DO_SET_MODE carries PX4's main and sub mode (param2, param3) with
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED: OFFBOARD for the flight, AUTO.LAND to land, AUTO.LOITER to
hold. PX4 1.14+ arms in OFFBOARD once setpoints stream (and never without RC in POSCTL), so the
mode is switched first; PX4 <= 1.13 (and the built-in SITL, which reports 1.13) arms first.
"""

from __future__ import annotations

from smc_offboard.offboard.autopilot import PX4_LAST_ACTUATOR, FirmwareVersion
from smc_offboard.wire import flight_modes as fm

#: What the offboard asks for (offboard, land, hold) as PX4's (main, sub) mode.
MODES = {"offboard": (fm.PX4Main.OFFBOARD, fm.PX4AutoSub.NONE),
         "land": (fm.PX4Main.AUTO, fm.PX4AutoSub.LAND),
         "hold": (fm.PX4Main.AUTO, fm.PX4AutoSub.LOITER)}


def set_mode_params(which: str) -> tuple[float, ...]:
    """MAV_CMD_DO_SET_MODE's params for ``which`` (offboard, land, hold)."""
    main, sub = MODES[which]
    return (float(fm.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(main), float(sub))


def custom_mode_set(p: tuple[float, ...]) -> int:
    """The HEARTBEAT custom_mode an accepted MAV_CMD_DO_SET_MODE with params ``p`` gives."""
    return fm.px4_custom_mode(int(p[1]), int(p[2]))


def mode_first(version: FirmwareVersion | None) -> bool:
    """Switch to OFFBOARD before arming: PX4 1.14+, or a PX4 that did not say its version."""
    return version is None or (version.major, version.minor) > PX4_LAST_ACTUATOR


__all__ = ["MODES", "custom_mode_set", "mode_first", "set_mode_params"]
