"""The commander: modes, arming checks, offboard rules, failsafes.

A pure state machine driven by simulated time; no sockets, no clock. Results are MAV_RESULT
numbers and events are (severity, text) pairs (:mod:`smc_sitl.status`) the MAVLink service
turns into COMMAND_ACK / STATUSTEXT.
What is the autopilot's own (the mode table and names, HEARTBEAT flags, when OFFBOARD is
available, the offboard-loss action) comes from the personality
(:mod:`smc_sitl.personalities.px4`).

PX4 behaviour: OFFBOARD (and arming in it) is available while the last setpoint is younger than
``COM_OF_LOSS_T``; losing the setpoints for ``COM_OF_LOSS_T`` in OFFBOARD switches to the
offboard-loss failsafe (``COM_OBL_ACT`` <= 1.13, ``COM_OBL_RC_ACT`` 1.14+); Mission needs a
mission; arming is refused in flight, tilted or with a sensor problem unless forced (param2 =
21196); disarming in flight likewise; auto-disarm ``COM_DISARM_LAND`` after landing and
``COM_DISARM_PRFLT`` after arming without taking off.

PX4 1.14+ (``personality.health_checks``; ``UserModeIntention.cpp``, ``HealthAndArmingChecks``,
``ModeUtil/mode_requirements.cpp``, ``Commander::arm`` / ``disarm``): a disarmed vehicle takes any
mode it knows, the mode's requirements are checked at arming (no offboard signal, no mission, no
manual control for Manual / Altitude / Position / Stabilized / Acro, Land and Return prevent
arming: "Arming denied: Resolve system health failures first"); armed, a mode that cannot run is
refused; disarming is allowed once the land detector (:mod:`smc_sitl.land_detector`) says landed
or maybe landed, and the auto-disarm follows its ``landed``; on disarm the mode returns to the
last one chosen that neither prevents arming nor is Takeoff (``UserModeIntention::onDisarm``).
"""

from __future__ import annotations

import math

from smc_offboard.wire import flight_modes as fm
from smc_sitl.config import SitlConfig
from smc_sitl.land_detector import LandDetector
from smc_sitl.personalities import px4
from smc_sitl.setpoints import Setpoint
from smc_sitl.status import Event, Result, Severity, SystemStatus

#: PX4 main modes and AUTO sub modes: the one definition both sides use.
MainMode = fm.PX4Main
AutoSub = fm.PX4AutoSub


#: HEARTBEAT base_mode flags.
BASE_CUSTOM_MODE_ENABLED = fm.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
BASE_SAFETY_ARMED = fm.MAV_MODE_FLAG_SAFETY_ARMED

MODE_NAMES = px4.MODE_NAMES


class Commander:
    """Arming, mode and failsafe state of the vehicle; every method takes simulated time."""

    def __init__(self, cfg: SitlConfig, *, armed: bool = False,
                 personality: px4.PX4 | None = None) -> None:
        self.cfg = cfg
        self.personality = personality or px4.PX4()
        self.armed = armed
        # PX4 1.14+ SIH without RC boots in Hold (the 1.15 ULogs: nav_state 4 from 0.08 s)
        self.main, self.sub = px4.HOLD if self.personality.health_checks else px4.POSCTL
        self.failsafe = False
        self.events: list[Event] = []
        self._last_sp: float | None = None
        #: The setpoint flown in OFFBOARD (it sets HEARTBEAT's stabilize flag).
        self.setpoint: Setpoint | None = None
        #: Offboard-loss action parameter value (None: COM_OBL_ACT of the config).
        self.loss_action: int | None = None
        #: Why the sensors would refuse arming ("" if they would not), set from CAL_*_ID.
        self.sensor_problem = ""
        #: Whether a mission is there to fly (Mission mode needs one).
        self.mission_available: bool = False
        self._armed_at = 0.0
        self._flown = armed
        self._landed_since: float | None = None
        #: PX4 1.14+: the land detector that decides disarming (None: the plant's contact).
        self.land_detector: LandDetector | None = (
            LandDetector() if self.personality.health_checks else None)
        #: PX4 1.14+: the mode to return to on disarm (``_nav_state_after_disarming``).
        self._after_disarm: tuple[MainMode, AutoSub] = self.mode

    # ---------------------------------------------------------------------------- identity
    @property
    def mode(self) -> tuple[MainMode, AutoSub]:
        return self.main, self.sub

    @property
    def armed_at_s(self) -> float:
        """Simulated time of the last arming."""
        return self._armed_at

    @property
    def custom_mode(self) -> int:
        return self.personality.custom_mode(self.mode)

    @property
    def base_mode(self) -> int:
        return self.personality.base_mode(self.mode, self.armed, self.setpoint)

    @property
    def mode_name(self) -> str:
        return self.personality.mode_name(self.mode)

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
        self._last_sp = t

    def offboard_signal(self, t: float) -> bool:
        """The offboard setpoints are there: the last one is younger than COM_OF_LOSS_T."""
        return self.personality.offboard_available(t, self._last_sp,
                                                   self.cfg.offboard.loss_timeout_s)

    # ------------------------------------------------------------------------------ arming
    def arm(self, t: float, arm: bool, force: bool, landed: bool, tilt_rad: float) -> Result:
        if arm == self.armed:
            return Result.ACCEPTED
        if arm:
            if not force:
                reason = self.arm_check(t, landed, tilt_rad)
                if reason and self.personality.health_checks:
                    # the reason is an event in PX4 (events protocol); here a STATUSTEXT too
                    self._say(Severity.INFO, f"Preflight Fail: {reason}")
                    self._say(Severity.CRITICAL,
                              "Arming denied: Resolve system health failures first")
                    return Result.TEMPORARILY_REJECTED
                if reason:
                    self._say(Severity.CRITICAL, f"Arming denied: {reason}")
                    return Result.TEMPORARILY_REJECTED
            self.armed, self._armed_at, self._flown = True, t, not landed
            self._landed_since = t if landed else None
            self._say(Severity.INFO, "Armed by external command")
            return Result.ACCEPTED
        ld = self.land_detector
        if ld is not None:
            landed = ld.landed or ld.maybe_landed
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
        if self.sensor_problem:
            return self.sensor_problem
        if self.personality.health_checks:
            if self.mode in px4.PREVENT_ARMING:
                return "Mode not suitable for arming"
            return self._cannot_run(t, self.mode)
        if self.main == MainMode.OFFBOARD and not self.offboard_signal(t):
            return "no offboard setpoint stream"
        if self.mode == px4.MISSION_MODE and not self.mission_available:
            return "no valid mission"
        return ""

    def _cannot_run(self, t: float, mode: tuple[MainMode, AutoSub]) -> str:
        """PX4 1.14+ mode requirements (``modeCheck.cpp``'s event texts); empty if it can run."""
        if mode[0] in px4.MANUAL_MAINS:
            return "No manual control input"
        if mode[0] == MainMode.OFFBOARD and not self.offboard_signal(t):
            return "No offboard signal"
        if mode == px4.MISSION_MODE and not self.mission_available:
            return "No valid mission available"
        return ""

    def _disarm(self, text: str) -> None:
        self.armed = False
        self.failsafe = False
        self._say(Severity.INFO, text)
        if self.personality.health_checks:  # UserModeIntention::onDisarm
            self._enter(*self._after_disarm)

    # ------------------------------------------------------------------------------- modes
    def set_mode(self, t: float, main: int, sub: int) -> Result:
        p = self.personality
        mode = p.requested_mode(main, sub)
        if mode is None:
            return Result.DENIED
        mm, sm = mode
        if p.health_checks:
            return self._set_mode_checked(t, mode)
        if not p.supported(mode):
            self._say(Severity.CRITICAL, f"Switching to mode {p.mode_name(mode)} is not "
                      "supported")
            return Result.UNSUPPORTED
        if mm == MainMode.OFFBOARD and not self.offboard_signal(t):
            self._say(Severity.CRITICAL, "Switching to Offboard is currently not available")
            return Result.TEMPORARILY_REJECTED
        if mode == px4.MISSION_MODE and not self.mission_available:
            self._say(Severity.CRITICAL, "Switching to Mission is currently not available: "
                      "no mission")
            return Result.TEMPORARILY_REJECTED
        self._enter(mm, sm)
        return Result.ACCEPTED

    def _set_mode_checked(self, t: float, mode: tuple[MainMode, AutoSub]) -> Result:
        """PX4 1.14+ ``UserModeIntention::change``: always while disarmed, armed only if the
        mode can run."""
        p = self.personality
        if not (p.supported(mode) or mode[0] in px4.MANUAL_MAINS):
            self._say(Severity.CRITICAL, f"Switching to mode {p.mode_name(mode)} is not "
                      "supported")
            return Result.UNSUPPORTED
        if self.armed:
            reason = self._cannot_run(t, mode)
            if reason:
                self._say(Severity.CRITICAL, f"Switching to {p.mode_name(mode)} is currently "
                          f"not available: {reason}")
                return Result.TEMPORARILY_REJECTED
        self._enter(*mode)
        if mode not in px4.PREVENT_ARMING and mode != px4.TAKEOFF:
            self._after_disarm = mode
        return Result.ACCEPTED

    def _enter(self, main: MainMode, sub: AutoSub) -> None:
        if (main, sub) != self.mode:
            self.main, self.sub = main, sub
            self._say(Severity.INFO, f"Mode: {self.personality.mode_name((main, sub))}")
        if main == MainMode.OFFBOARD:
            self.failsafe = False

    def enter(self, mode: tuple[MainMode, AutoSub]) -> None:
        """Switch to ``mode`` unconditionally (the autopilot's own transitions)."""
        self._enter(*mode)

    def takeoff_complete(self) -> None:
        if self.mode == (MainMode.AUTO, AutoSub.TAKEOFF):
            self._enter(MainMode.AUTO, AutoSub.LOITER)
            if self.personality.health_checks:  # a user-intention change to Hold in PX4
                self._after_disarm = px4.HOLD

    # ----------------------------------------------------------------------------- periodic
    def update(self, t: float, landed: bool) -> None:
        """Failsafes (armed) and auto-disarm, once per control step; ``landed`` is the plant's
        ground contact (the land detector's ``landed`` on 1.14+)."""
        cm = self.cfg.commander
        if self.land_detector is not None:
            landed = self.land_detector.landed
        if self.armed and self.main == MainMode.OFFBOARD and self._last_sp is not None and (
                t - self._last_sp > self.cfg.offboard.loss_timeout_s):
            action = self.cfg.offboard.loss_action if self.loss_action is None else (
                self.loss_action)
            mode, what = self.personality.loss_mode(action)
            self.failsafe = True
            self._say(Severity.CRITICAL, f"Failsafe activated: offboard control lost, {what}")
            self._enter(*mode)
        on_ground = self._on_ground_s(t, landed)
        if on_ground is None:
            return
        if self._flown and on_ground >= cm.disarm_land_s:
            self._disarm("Disarmed by landing")
        elif (not self._flown and cm.disarm_preflight_s > 0.0
              and t - self._armed_at >= cm.disarm_preflight_s):
            self._disarm("Disarmed: not taken off")

    def _on_ground_s(self, t: float, landed: bool) -> float | None:
        """Armed and on the ground: for how long (None when disarmed or flying; a vehicle that
        leaves the ground has ``_flown``)."""
        if not self.armed:
            return None
        if not landed:
            self._flown = True
            self._landed_since = None
            return None
        if self._landed_since is None:
            self._landed_since = t
        return t - self._landed_since
