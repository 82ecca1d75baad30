"""The commander: modes, arming checks, offboard rules, failsafes, PX4 custom-mode encoding.

A pure state machine driven by simulated time; no sockets, no clock. Results are MAV_RESULT
numbers and events are (severity, text) pairs the server turns into COMMAND_ACK / STATUSTEXT.

PX4 behaviour copied: OFFBOARD (and arming in it) needs a setpoint stream faster than
``COM_OF_MIN_HZ`` for ``COM_OF_STREAM_T``; losing it for ``COM_OF_LOSS_T`` switches to the
``COM_OBL_ACT`` failsafe (0 land, 1 hold); arming is refused in flight or tilted unless forced
(param2 = 21196); disarming in flight likewise; auto-disarm ``COM_DISARM_LAND`` after landing and
``COM_DISARM_PRFLT`` after arming without taking off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

from smc_offboard import flight_modes as fm
from smc_sitl.config import SitlConfig

#: COMPONENT_ARM_DISARM param2 magic that skips the checks.
FORCE_MAGIC = 21196


#: PX4 main modes and AUTO sub modes: the one definition both sides use.
MainMode = fm.PX4Main
AutoSub = fm.PX4AutoSub


class Result(IntEnum):
    """MAV_RESULT."""

    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4


class Severity(IntEnum):
    """MAV_SEVERITY."""

    EMERGENCY = 0
    CRITICAL = 2
    WARNING = 4
    NOTICE = 5
    INFO = 6


class SystemStatus(IntEnum):
    """MAV_STATE."""

    STANDBY = 3
    ACTIVE = 4
    CRITICAL = 5


#: HEARTBEAT base_mode flags.
BASE_CUSTOM_MODE_ENABLED = fm.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
BASE_SAFETY_ARMED = fm.MAV_MODE_FLAG_SAFETY_ARMED

MODE_NAMES = {(MainMode.POSCTL, AutoSub.NONE): "Position", (MainMode.OFFBOARD, AutoSub.NONE):
              "Offboard", (MainMode.AUTO, AutoSub.LOITER): "Hold",
              (MainMode.AUTO, AutoSub.LAND): "Land", (MainMode.AUTO, AutoSub.TAKEOFF): "Takeoff"}


@dataclass(frozen=True, slots=True)
class Event:
    severity: Severity
    text: str


class Commander:
    """Arming, mode and failsafe state of the vehicle; every method takes simulated time."""

    def __init__(self, cfg: SitlConfig, *, armed: bool = False) -> None:
        self.cfg = cfg
        self.armed = armed
        self.main: MainMode = MainMode.POSCTL
        self.sub: AutoSub = AutoSub.NONE
        self.failsafe = False
        self.events: list[Event] = []
        self._stream_start: float | None = None
        self._last_sp: float | None = None
        self._armed_at = 0.0
        self._flown = armed
        self._landed_since: float | None = None

    # ---------------------------------------------------------------------------- identity
    @property
    def mode(self) -> tuple[MainMode, AutoSub]:
        return self.main, self.sub

    @property
    def custom_mode(self) -> int:
        return fm.px4_custom_mode(self.main, self.sub)

    @property
    def base_mode(self) -> int:
        return BASE_CUSTOM_MODE_ENABLED | (BASE_SAFETY_ARMED if self.armed else 0)

    @property
    def system_status(self) -> SystemStatus:
        if self.failsafe:
            return SystemStatus.CRITICAL
        return SystemStatus.ACTIVE if self.armed else SystemStatus.STANDBY

    def _say(self, severity: Severity, text: str) -> None:
        self.events.append(Event(severity, text))

    # ---------------------------------------------------------------------------- offboard
    def on_setpoint(self, t: float) -> None:
        """An offboard setpoint arrived at ``t``."""
        gap = 1.0 / self.cfg.offboard.min_rate_hz
        if self._last_sp is None or t - self._last_sp > gap:
            self._stream_start = t
        self._last_sp = t

    def offboard_signal(self, t: float) -> bool:
        """A stream faster than min_rate_hz has run for stream_time_s and is still running."""
        ob = self.cfg.offboard
        if self._last_sp is None or self._stream_start is None:
            return False
        return (t - self._last_sp <= 1.0 / ob.min_rate_hz
                and t - self._stream_start >= ob.stream_time_s - 1e-9)

    # ------------------------------------------------------------------------------ arming
    def arm(self, t: float, arm: bool, force: bool, landed: bool, tilt_rad: float) -> Result:
        if arm == self.armed:
            return Result.ACCEPTED
        if arm:
            if not force:
                reason = self.arm_check(t, landed, tilt_rad)
                if reason:
                    self._say(Severity.CRITICAL, f"Arming denied: {reason}")
                    return Result.TEMPORARILY_REJECTED
            self.armed, self._armed_at, self._flown = True, t, not landed
            self._landed_since = t if landed else None
            self._say(Severity.INFO, "Armed by external command")
            return Result.ACCEPTED
        if not landed and not force:
            self._say(Severity.CRITICAL, "Disarming denied: not landed")
            return Result.TEMPORARILY_REJECTED
        self._disarm("Disarmed by external command")
        return Result.ACCEPTED

    def arm_check(self, t: float, landed: bool, tilt_rad: float) -> str:
        """Why arming would be refused now; empty if the pre-arm checks pass."""
        if not landed:
            return "vehicle not landed"
        if math.degrees(tilt_rad) > self.cfg.commander.arm_max_tilt_deg:
            return "vehicle tilted"
        if self.main == MainMode.OFFBOARD and not self.offboard_signal(t):
            return "no offboard setpoint stream"
        return ""

    def _disarm(self, text: str) -> None:
        self.armed = False
        self.failsafe = False
        self._say(Severity.INFO, text)

    # ------------------------------------------------------------------------------- modes
    def set_mode(self, t: float, main: int, sub: int) -> Result:
        try:
            mm = MainMode(main)
        except ValueError:
            return Result.DENIED
        if mm == MainMode.AUTO:
            try:
                sm = AutoSub(sub)
            except ValueError:
                return Result.DENIED
            if sm == AutoSub.NONE:
                sm = AutoSub.LOITER
        else:
            sm = AutoSub.NONE
        if (mm, sm) not in MODE_NAMES:
            self._say(Severity.CRITICAL, f"Switching to mode {mm.name} is not supported")
            return Result.UNSUPPORTED
        if mm == MainMode.OFFBOARD and not self.offboard_signal(t):
            self._say(Severity.CRITICAL, "Switching to Offboard is currently not available")
            return Result.TEMPORARILY_REJECTED
        self._enter(mm, sm)
        return Result.ACCEPTED

    def _enter(self, main: MainMode, sub: AutoSub) -> None:
        if (main, sub) != self.mode:
            self.main, self.sub = main, sub
            self._say(Severity.INFO, f"Mode: {MODE_NAMES[(main, sub)]}")
        if main == MainMode.OFFBOARD:
            self.failsafe = False

    def takeoff_complete(self) -> None:
        if self.mode == (MainMode.AUTO, AutoSub.TAKEOFF):
            self._enter(MainMode.AUTO, AutoSub.LOITER)

    # ----------------------------------------------------------------------------- periodic
    def update(self, t: float, landed: bool) -> None:
        """Failsafes (armed) and auto-disarm, once per control step."""
        cm = self.cfg.commander
        if self.armed and self.main == MainMode.OFFBOARD and self._last_sp is not None and (
                t - self._last_sp > self.cfg.offboard.loss_timeout_s):
            land = self.cfg.offboard.loss_action == 0
            self.failsafe = True
            self._say(Severity.CRITICAL, "Failsafe activated: offboard control lost, "
                      + ("landing" if land else "holding"))
            self._enter(MainMode.AUTO, AutoSub.LAND if land else AutoSub.LOITER)
        if not self.armed:
            return
        if not landed:
            self._flown = True
            self._landed_since = None
            return
        if self._landed_since is None:
            self._landed_since = t
        if self._flown and t - self._landed_since >= cm.disarm_land_s:
            self._disarm("Disarmed by landing")
        elif (not self._flown and cm.disarm_preflight_s > 0.0
              and t - self._armed_at >= cm.disarm_preflight_s):
            self._disarm("Disarmed: not taken off")
