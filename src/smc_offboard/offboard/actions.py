"""Arm, switch mode, take off and land, on whichever autopilot the session found: PX4's
commands in :mod:`~smc_offboard.offboard.px4_actions`, ArduPilot's in
:mod:`~smc_offboard.offboard.ardupilot_actions`.

PX4 1.14+ and ArduPilot switch to OFFBOARD / GUIDED before arming; a refused arming is asked
again every second while the estimate may still be settling.
"""

from __future__ import annotations

from smc_offboard.offboard import ardupilot_actions, px4_actions
from smc_offboard.offboard.ardupilot_actions import (
    MAV_CMD_NAV_TAKEOFF,
    NavTakeoff,
    needs_nav_takeoff,
    takeoff_altitude_m,
    takeoff_params,
)
from smc_offboard.offboard.autopilot import FirmwareVersion
from smc_offboard.offboard.config import FlightAborted, FlightConfig
from smc_offboard.offboard.session import Session
from smc_offboard.wire import flight_modes as fm
from smc_offboard.wire import link


def mode_first(autopilot: int, version: FirmwareVersion | None) -> bool:
    """Switch to OFFBOARD / GUIDED before arming, and arm in it: PX4 1.14+ arms in OFFBOARD
    once setpoints stream (and never without RC in POSCTL), ArduCopter arms in GUIDED.
    PX4 <= 1.13 (and the built-in SITL, which reports 1.13) arms first, as before."""
    return autopilot != fm.MAV_AUTOPILOT_PX4 or px4_actions.mode_first(version)


class AutopilotActions:
    """The commands that move the autopilot from one flight phase to the next."""

    def __init__(self, cfg: FlightConfig, session: Session) -> None:
        self.cfg = cfg
        self.session = session
        self._arm_retry_at: float | None = None
        self._arm_noted = False

    # ------------------------------------------------------------------ state
    def in_companion_mode(self) -> bool:
        """In OFFBOARD (PX4) or GUIDED (ArduPilot)."""
        return fm.is_offboard(self.session.autopilot, self.session.custom_mode)

    def mode_name(self) -> str:
        return fm.mode_name(self.session.autopilot, self.session.custom_mode)

    def companion_mode_name(self) -> str:
        return "OFFBOARD" if self.session.autopilot == fm.MAV_AUTOPILOT_PX4 else "GUIDED"

    def ardupilot(self) -> bool:
        return self.session.autopilot == fm.MAV_AUTOPILOT_ARDUPILOTMEGA

    def holding(self) -> bool:
        """A HEARTBEAT (not our request's ACK) says the position hold the offboard asks for
        (PX4 AUTO.LOITER, ArduCopter BRAKE)."""
        mode = self.session.heartbeat_mode
        if mode is None:
            return False
        if self.ardupilot():
            return mode == ardupilot_actions.custom_mode_set(
                ardupilot_actions.set_mode_params("hold"))
        return mode == px4_actions.custom_mode_set(px4_actions.set_mode_params("hold"))

    def mode_first(self) -> bool:
        return mode_first(self.session.autopilot, self.session.autopilot_version)

    def next_phase(self) -> str:
        """The next of arm / mode switch, or the flight once armed in the companion mode."""
        ses = self.session
        armed, mode = ses.armed, self.in_companion_mode()
        if armed and mode:
            if not self.cfg.takeoff:
                return "scenario"
            return ("nav_takeoff" if needs_nav_takeoff(ses.autopilot, ses.output, True,
                                                       ses.armed_at_start) else "takeoff")
        if self.mode_first():
            return "mode" if not mode else "arm"
        return "arm" if not armed else "mode"

    # ------------------------------------------------------------------ commands
    def arm(self) -> None:
        self._arm_retry_at = None
        self.session.commands.submit(link.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,), optional=True)

    def arm_refused(self) -> None:
        """The arm command was refused or not answered: ask again every second while the
        estimate may still be settling (ArduPilot's pre-arm checks after the EKF origin),
        until ``ekf_timeout_s`` from the start; then give up with the refusal."""
        ses = self.session
        now = ses.clock()
        if self._arm_retry_at is None:
            self._arm_retry_at = now + 1.0
            return
        if now < self._arm_retry_at:
            return
        result = ses.commands.result_of(link.MAV_CMD_COMPONENT_ARM_DISARM)
        why = ("no COMMAND_ACK" if result is None else link.mav_result_name(result))
        if ses.last_statustext:
            why += f" ({ses.last_statustext})"
        if now - ses.commands.created > max(self.cfg.ekf_timeout_s,
                                            self.cfg.prestream_s + 10.0):
            raise FlightAborted(f"arming refused: {why}")
        if not self._arm_noted:
            self._arm_noted = True
            ses.record.say(f"arming refused ({why}); asking again every second up to "
                           f"{self.cfg.ekf_timeout_s:g} s after the start")
        self._arm_retry_at = None
        ses.commands.submit(link.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,), optional=True)

    def disarm(self) -> None:
        """A normal disarm (PX4 refuses it until its land detector says landed)."""
        self.session.commands.submit(link.MAV_CMD_COMPONENT_ARM_DISARM, (0.0,), optional=True)

    def set_mode(self, which: str, wait: bool = True) -> None:
        """Ask for ``which`` (offboard, land, hold); ``wait``: retried until acknowledged."""
        if self.session.autopilot == fm.MAV_AUTOPILOT_ARDUPILOTMEGA:
            params = ardupilot_actions.set_mode_params(which)
        else:
            params = px4_actions.set_mode_params(which)
        if wait:
            self.session.commands.submit(link.MAV_CMD_DO_SET_MODE, params)
        else:
            self.session.commands.send_once(link.MAV_CMD_DO_SET_MODE, params)

    def nav_takeoff(self, start_height_m: float, t_s: float) -> NavTakeoff:
        """ArduCopter's MAV_CMD_NAV_TAKEOFF to the scenario's start height, asked at ``t_s``."""
        alt = takeoff_altitude_m(start_height_m, self.cfg.takeoff_climb_m)
        nav = NavTakeoff(alt, t_s, self.cfg.nav_takeoff_timeout_s)
        self.session.commands.submit(MAV_CMD_NAV_TAKEOFF, takeoff_params(alt))
        return nav


__all__ = ["AutopilotActions", "mode_first"]
