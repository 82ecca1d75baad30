"""ArduCopter's arming, modes and auto-disarm over the shared commander (``Copter::set_mode``,
``AP_Arming_Copter.cpp``: "PreArm: Need Position Estimate", "Arming motors" / "Disarming
motors"; ``motors.cpp`` ``auto_disarm_check``: DISARM_DELAY; ``mode_land.cpp`` /
``mode_rtl.cpp``: disarm at touch-down)."""

from __future__ import annotations

import math
from collections.abc import Callable

from smc_offboard.wire import flight_modes as fm
from smc_sitl.autopilot import AutoSub, Commander, MainMode
from smc_sitl.clock import SimClock
from smc_sitl.config import SitlConfig
from smc_sitl.personalities.ardupilot.ekf import EkfTimeline
from smc_sitl.personalities.ardupilot.params import ArduParamTable
from smc_sitl.personalities.ardupilot.personality import (
    GUIDED,
    GUIDED_TAKEOFF,
    LANDING_MODES,
    MAV_STATE_BOOT,
    MODES,
    NAMES,
    NEEDS_POSITION,
    NOT_ARMABLE,
    ArduCopter,
    N,
)
from smc_sitl.status import Result, Severity, SystemStatus


class ArduCopterCommander(Commander):
    """Arming, modes and auto-disarm as ArduCopter: any mode while disarmed, the position
    modes armed only with a position estimate ("Mode change to GUIDED failed: requires
    position"); arming refused with "PreArm: Need Position Estimate" in them, "Arm: Mode not
    armable" in LAND / RTL; disarm at touch-down in LAND / RTL after MOT_SPOOL_TIME, otherwise
    DISARM_DELAY on the ground; no mode STATUSTEXT; MAV_RESULT_FAILED for what is refused."""

    def __init__(self, cfg: SitlConfig, personality: ArduCopter, clock: SimClock,
                 params: ArduParamTable, ekf: EkfTimeline, armed: bool = False) -> None:
        super().__init__(cfg, armed=armed, personality=personality)  # type: ignore[arg-type]
        self.clock, self.params, self.ekf = clock, params, ekf
        #: What arming does beyond the commander (home and the EKF origin sent again).
        self.on_armed: Callable[[], None] = lambda: None
        self.main, self.sub = MODES[N["STABILIZE"]]
        self.landed = True

    @property
    def system_status(self) -> SystemStatus:
        if self.clock.t_s < self.params.ap.ekf.boot_s:
            return MAV_STATE_BOOT  # type: ignore[return-value]
        if self.failsafe:
            return SystemStatus.CRITICAL
        return SystemStatus.STANDBY if self.landed else SystemStatus.ACTIVE

    def _enter(self, main: MainMode, sub: AutoSub) -> None:
        self.main, self.sub = main, sub

    def set_ap_mode(self, t: float, number: int) -> Result:
        """``Copter::set_mode`` for a GCS request (DO_SET_MODE, SET_MODE)."""
        mode = MODES.get(number)
        if mode is None:
            self._say(Severity.WARNING, "No such mode" if number not in fm.ARDUCOPTER.values()
                      else f"Mode {number} not simulated here")
            return Result.FAILED
        if self.mode == GUIDED_TAKEOFF and mode == GUIDED:
            return Result.ACCEPTED
        if self.armed and mode in NEEDS_POSITION and not self.ekf.position_ok:
            self._say(Severity.WARNING,
                      f"Mode change to {NAMES[number]} failed: requires position")
            return Result.FAILED
        self._enter(*mode)
        return Result.ACCEPTED

    def arm(self, t: float, arm: bool, force: bool, landed: bool, tilt_rad: float) -> Result:
        if arm == self.armed:
            return Result.ACCEPTED
        if arm:
            if not force:
                reason = self.arm_check(t, landed, tilt_rad)
                if reason:
                    self._say(Severity.CRITICAL, reason)
                    return Result.FAILED
            self.armed, self._armed_at, self._flown = True, t, not landed
            self._landed_since = t if landed else None
            self._say(Severity.INFO, "Arming motors")
            self.on_armed()
            return Result.ACCEPTED
        if not landed and not force:  # "do not allow disarm via mavlink if we think we are
            return Result.FAILED       # flying" (AP_Arming_Copter::disarm)
        self._disarm("Disarming motors")
        return Result.ACCEPTED

    def arm_check(self, t: float, landed: bool, tilt_rad: float) -> str:
        """The first failing check as ArduPilot words it ("PreArm: " / "Arm: "), or ""."""
        if t < self.params.ap.ekf.boot_s:
            return "PreArm: AHRS: EKF3 not started"
        if self.mode in NOT_ARMABLE:
            return "Arm: Mode not armable"
        if self.mode in NEEDS_POSITION and not self.ekf.position_ok:
            return "PreArm: Need Position Estimate"
        if math.degrees(tilt_rad) > self.params.ap.frame.angle_max_cdeg / 100.0:
            return "Arm: Leaning"
        return ""

    def _disarm(self, text: str) -> None:
        self.armed = False
        self.failsafe = False
        self._say(Severity.INFO, "Disarming motors")

    def takeoff_complete(self) -> None:
        if self.mode == GUIDED_TAKEOFF:
            self._enter(*GUIDED)

    def update(self, t: float, landed: bool) -> None:
        """``auto_disarm_check`` and the landing modes' disarm at touch-down."""
        self.landed = landed
        on_ground = self._on_ground_s(t, landed)
        if on_ground is None:
            return
        if self.mode in LANDING_MODES and self._flown:
            if on_ground >= self.params.ap.arming.spool_time_s:
                self._disarm("")
            return
        delay = self.params.ap.arming.disarm_delay_s
        if delay > 0 and on_ground >= delay and self.mode != GUIDED_TAKEOFF:
            self._disarm("")
