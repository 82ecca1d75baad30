"""ArduCopter as this SITL plays it (``smc-sitl --autopilot ardupilot``): ArduPilot master of
2025-05-02 ("ArduCopter V4.7.0-dev (bab1606c)", the firmware of the shared log
``arducopter-sitl-smc-offboard-rates-s1``) behind the same plant.

Sources (ArduPilot): ``ArduCopter/mode.h`` (mode numbers, :data:`smc_offboard.wire.flight_modes.
ARDUCOPTER`), ``GCS_MAVLink_Copter.cpp`` (``base_mode``: GUIDED_ENABLED while the horizontal
position controller runs; ``vehicle_system_status``; ``handle_message_set_attitude_target``:
:func:`smc_sitl.mavlink_link.decode_ardupilot`; ``capabilities``), ``mode_guided.cpp``
(``set_angle``, ``angle_control_run``: GUID_TIMEOUT -> level and hold, a positive climb rate or
thrust takes off, GUID_OPTIONS bit 3 thrust as thrust, climb rate limited to WPNAV_SPEED_UP /
DN), ``mode_land.cpp`` / ``mode_rtl.cpp`` (disarm at touch-down), ``motors.cpp``
(``auto_disarm_check``: DISARM_DELAY), ``AP_Arming_Copter.cpp`` ("PreArm: Need Position
Estimate", "Arming motors" / "Disarming motors"), ``GCS_Common.cpp`` (REQUEST_DATA_STREAM,
SET_MESSAGE_INTERVAL, AUTOPILOT_VERSION ``major << 24 | minor << 16 | patch << 8 | type``),
``GCS_Param.cpp`` (PARAM_VALUE: the value as a float of the declared type, no hash). Defaults
and the EKF timeline are the shared log's (its PARM records, STATUSTEXTs and first messages).

The simulated RC is ArduPilot SITL's (``SITL_State::init``: channels 1, 2, 4 at 1500, throttle
at 1000): sticks centred, throttle at its minimum. So STABILIZE gives
no thrust, ALT_HOLD and LOITER descend at PILOT_SPEED_DN and land (as in ArduPilot SITL without
``rc 3 1500``). The commander's internal modes are PX4 main / sub tuples; ArduCopter's map onto
them (:data:`MODES`) so that the shared commander, navigator and flight control keep working.
"""

from __future__ import annotations

import dataclasses
import math
import select
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from smc_offboard.autopilots.ardupilot_atc import ArduCopterATC
from smc_offboard.autopilots.ardupilot_target import ARMING_DELAY_S
from smc_offboard.autopilots.px4_cascade import PositionControl
from smc_offboard.core.frames import Quat, quat_from_euler
from smc_offboard.core.params import (
    PARAMS_DIR,
    ArduCopterATCGains,
    ParamError,
    VehicleParams,
    load,
    px4_param,
)
from smc_offboard.core.types import Command, Vec3, VehicleState
from smc_offboard.wire import flight_modes as fm
from smc_sitl import mavlink_link as ml
from smc_sitl.autopilot import AutoSub, Commander, Event, MainMode, Result, Severity, SystemStatus
from smc_sitl.clock import Pacer
from smc_sitl.config import VEHICLE_PARAM_NAMES, SitlConfig, _set_path, param_entries
from smc_sitl.flight import AttitudeTarget, FlightControl, PositionTarget
from smc_sitl.mission import MissionItem
from smc_sitl.navigator import Leg
from smc_sitl.personalities import ExtraParam, Identity
from smc_sitl.personalities import px4 as _px4
from smc_sitl.server import LinkSpec, Sitl, _hz_to_us
from smc_sitl.setpoints import ActuatorSetpoint, AttitudeSetpoint, PositionSetpoint, Setpoint

NAN = math.nan
Mode = tuple[MainMode, AutoSub]

# --------------------------------------------------------------------------------- identity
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
}
#: GUIDED's NAV_TAKEOFF (ModeGuided SubMode::TakeOff): still GUIDED on the wire.
GUIDED_TAKEOFF: Mode = (MainMode.AUTO, AutoSub.TAKEOFF)
GUIDED: Mode = MODES[N["GUIDED"]]
GUIDED_NOGPS: Mode = MODES[N["GUIDED_NOGPS"]]
LAND: Mode = MODES[N["LAND"]]
RTL: Mode = MODES[N["RTL"]]
NUMBERS: dict[Mode, int] = {m: n for n, m in MODES.items()} | {GUIDED_TAKEOFF: N["GUIDED"]}
#: ArduCopter's Mode::name().
NAMES = {0: "STABILIZE", 2: "ALT_HOLD", 4: "GUIDED", 5: "LOITER", 6: "RTL", 9: "LAND",
         20: "GUIDED_NoGPS"}
#: Modes that need a position estimate (Mode::requires_GPS()).
NEEDS_POSITION = frozenset({GUIDED, GUIDED_TAKEOFF, MODES[N["LOITER"]], RTL})
#: Modes ArduCopter will not arm in (allows_arming() false).
NOT_ARMABLE = frozenset({LAND, RTL})
#: Modes in which the guided targets are taken (Mode::in_guided_mode()).
GUIDED_MODES = frozenset({GUIDED, GUIDED_TAKEOFF, GUIDED_NOGPS})
#: Modes that land and disarm at touch-down.
LANDING_MODES = frozenset({LAND, RTL})

#: GUID_OPTIONS bit 3: SET_ATTITUDE_TARGET's thrust is thrust, not a climb-rate stick.
GUID_THRUST_AS_THRUST = 8

# ------------------------------------------------------------------------------ parameters
# MAV_PARAM_TYPE ArduPilot declares (AP_Int8 / AP_Int16 / AP_Int32 / AP_Float)
INT8, INT16, INT32, REAL32 = 2, 4, 6, 9


def _p(name: str, unit: str, lo: float, hi: float, ptype: int, doc: str = "",
       writable: bool = True) -> Any:
    """A schema field exposed as ArduPilot parameter ``name`` of MAV_PARAM_TYPE ``ptype``."""
    meta = px4_param(name, unit, lo, hi, writable=writable, doc=doc).metadata
    return field(metadata={**meta, "ptype": ptype})


@dataclass(frozen=True)
class Guided:
    options: int = _p("GUID_OPTIONS", "", 0, 65535, INT32, "bit 3 (8): thrust is thrust")
    timeout_s: float = _p("GUID_TIMEOUT", "s", 0.1, 5.0, REAL32)


@dataclass(frozen=True)
class WPNav:
    speed_cm_s: float = _p("WPNAV_SPEED", "cm/s", 10.0, 2000.0, REAL32)
    speed_up_cm_s: float = _p("WPNAV_SPEED_UP", "cm/s", 10.0, 1000.0, REAL32)
    speed_dn_cm_s: float = _p("WPNAV_SPEED_DN", "cm/s", 10.0, 500.0, REAL32)
    radius_cm: float = _p("WPNAV_RADIUS", "cm", 5.0, 1000.0, REAL32)


@dataclass(frozen=True)
class Pilot:
    speed_up_cm_s: int = _p("PILOT_SPEED_UP", "cm/s", 50, 500, INT16)
    speed_dn_cm_s: int = _p("PILOT_SPEED_DN", "cm/s", 0, 500, INT16, "0: PILOT_SPEED_UP")


@dataclass(frozen=True)
class Land:
    speed_cm_s: int = _p("LAND_SPEED", "cm/s", 30, 200, INT16)
    speed_high_cm_s: int = _p("LAND_SPEED_HIGH", "cm/s", 0, 500, INT16, "0: WPNAV_SPEED_DN")
    alt_low_cm: int = _p("LAND_ALT_LOW", "cm", 100, 10000, INT16)


@dataclass(frozen=True)
class Rtl:
    alt_cm: int = _p("RTL_ALT", "cm", 30, 300000, INT32)
    alt_final_cm: int = _p("RTL_ALT_FINAL", "cm", 0, 1000, INT16)
    loit_time_ms: int = _p("RTL_LOIT_TIME", "ms", 0, 60000, INT32)
    speed_cm_s: int = _p("RTL_SPEED", "cm/s", 0, 2000, INT16, "0: WPNAV_SPEED")


@dataclass(frozen=True)
class Arming:
    disarm_delay_s: int = _p("DISARM_DELAY", "s", 0, 127, INT8, "0 off")
    spool_time_s: float = _p("MOT_SPOOL_TIME", "s", 0.0, 2.0, REAL32)


@dataclass(frozen=True)
class Frame:
    angle_max_cdeg: int = _p("ANGLE_MAX", "cdeg", 1000, 8000, INT16)
    frame_class: int = _p("FRAME_CLASS", "", 0, 15, INT8, writable=False)
    frame_type: int = _p("FRAME_TYPE", "", 0, 18, INT8, writable=False)
    sysid: int = _p("MAV_SYSID", "", 1, 255, INT16, writable=False)


@dataclass(frozen=True)
class Ekf:
    boot_s: float = _p("SIM_BOOT_S", "s", 0.0, 60.0, REAL32, writable=False)
    origin_s: float = _p("SIM_EKF_ORIGIN_S", "s", 0.0, 600.0, REAL32)
    warmup_s: float = _p("SIM_EKF_WARMUP_S", "s", 0.0, 600.0, REAL32)


def _hz(name: str) -> Any:
    return _p(name, "Hz", 0, 50, INT16)


@dataclass(frozen=True)
class StreamGroups:
    """One link's stream-group rates (``GCS_MAVLINK_Parameters``), Hz."""

    raw_sens: int = _hz("RAW_SENS")
    ext_stat: int = _hz("EXT_STAT")
    rc_chan: int = _hz("RC_CHAN")
    raw_ctrl: int = _hz("RAW_CTRL")
    position: int = _hz("POSITION")
    extra1: int = _hz("EXTRA1")
    extra2: int = _hz("EXTRA2")
    extra3: int = _hz("EXTRA3")
    params: int = _hz("PARAMS")
    adsb: int = _hz("ADSB")


@dataclass(frozen=True)
class Streams:
    mav1: StreamGroups = field(metadata={"param_prefix": "MAV1_"})
    mav2: StreamGroups = field(metadata={"param_prefix": "MAV2_"})
    mav3: StreamGroups = field(metadata={"param_prefix": "MAV3_"})


@dataclass(frozen=True)
class ArduCopterParams:
    """The schema of ``params/ardupilot.yaml``: ArduCopter's parameters this SITL implements."""

    guided: Guided
    wpnav: WPNav
    pilot: Pilot
    land: Land
    rtl: Rtl
    arming: Arming
    frame: Frame
    ekf: Ekf
    streams: Streams


def load_ardupilot(params_dir: Path = PARAMS_DIR) -> ArduCopterParams:
    """``params_dir/ardupilot.yaml`` through the validated loader."""
    return load(params_dir / "ardupilot.yaml", ArduCopterParams)


#: REQUEST_DATA_STREAM's MAV_DATA_STREAM -> the stream group (``handle_request_data_stream``).
DATA_STREAMS = {1: "raw_sens", 2: "ext_stat", 3: "rc_chan", 4: "raw_ctrl", 6: "position",
                10: "extra1", 11: "extra2", 12: "extra3"}
#: Stream group -> the messages of it this SITL sends (ArduCopter's STREAM_*_msgs; the others,
#: RAW_IMU, MEMINFO, AHRS, SIMSTATE, ..., are not simulated).
GROUP_MESSAGES: dict[str, tuple[str, ...]] = {
    "ext_stat": ("sys_status", "gps_raw_int"),
    "position": ("global_position_int", "local_position_ned"),
    "rc_chan": ("servo_output_raw",),
    "extra1": ("attitude",),
    "extra2": ("vfr_hud",),
    "extra3": ("system_time", "battery_status"),
}
#: Withheld until the EKF has a position estimate ("EKF3 IMU0 is using GPS").
NEED_POSITION = frozenset({ml.STREAM_IDS["local_position_ned"],
                           ml.STREAM_IDS["global_position_int"],
                           ml.STREAM_IDS["position_target_local_ned"]})
#: Withheld until the EKF has an origin ("EKF3 IMU0 origin set").
MSG_ID_GPS_GLOBAL_ORIGIN = ml.mav2.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN
NEED_ORIGIN = frozenset({ml.STREAM_IDS["home_position"], MSG_ID_GPS_GLOBAL_ORIGIN})


#: The attitude controller's switches ArduPilot declares AP_Int8.
ATC_INT8 = frozenset({"ATC_RATE_FF_ENAB", "ATC_ANGLE_BOOST"})


class ArduParamTable:
    """ArduCopter's parameter table: ``params/ardupilot.yaml`` (:class:`ArduCopterParams`),
    the attitude controller's ATC_* / MOT_* (when its gains carry parameter names), the
    vehicle constants ``SIM_*`` (read-only) and the counters. Values go out as floats of the
    declared type (:func:`smc_sitl.mavlink_link.encode_param_value_cast`)."""

    def __init__(self, ap: ArduCopterParams, vehicle: VehicleParams, counters: dict[str, int],
                 atc_gains: Any = None) -> None:
        self.ap = ap
        self.atc_gains = atc_gains
        self._vehicle = vehicle
        self.counters = counters
        self._entries = {e.name: e for e in param_entries(ArduCopterParams)}
        self._types = {e.name: _ptype(ArduCopterParams, e.path) for e in self._entries.values()}
        self._atc = ({} if atc_gains is None or not dataclasses.is_dataclass(atc_gains) else
                     {e.name: e for e in param_entries(type(atc_gains))
                      if e.name not in self._entries})
        self._names = (list(self._entries) + list(self._atc) + list(VEHICLE_PARAM_NAMES.values())
                       + list(counters))

    def names(self) -> list[str]:
        return self._names

    def is_int(self, name: str) -> bool:
        return self.param_type(name) != REAL32

    def param_type(self, name: str) -> int:
        if name in self._types:
            return self._types[name]
        e = self._atc.get(name)
        if e is not None:
            return INT8 if name in ATC_INT8 else INT32 if e.is_int else REAL32
        return INT32 if name in self.counters else REAL32

    def get(self, name: str) -> float | int | None:
        e = self._entries.get(name)
        if e is not None:
            return _walk(self.ap, e.path)  # type: ignore[no-any-return]
        e = self._atc.get(name)
        if e is not None:
            return _walk(self.atc_gains, e.path)  # type: ignore[no-any-return]
        for fname, pname in VEHICLE_PARAM_NAMES.items():
            if pname == name:
                return getattr(self._vehicle, fname)  # type: ignore[no-any-return]
        return self.counters.get(name)

    def set(self, name: str, value: float) -> str | None:
        """Apply ``name = value`` (an integer type takes the rounded value, as ArduPilot casts
        it); None on success, else why not (read-only, not finite, outside the loader's
        bounds)."""
        table, obj = ((self._entries, "ap") if name in self._entries else
                      (self._atc, "atc_gains") if name in self._atc else (None, ""))
        if table is None:
            return f"{name}: unknown or read-only parameter"
        e = table[name]
        if not e.writable:
            return f"{name}: read-only parameter"
        if not math.isfinite(value):
            return f"{name}: value must be finite"
        new: float | int = int(round(value)) if e.is_int else float(value)
        try:
            setattr(self, obj, _set_path(getattr(self, obj), e.path, new, f"PARAM_SET {name}"))
        except ParamError as exc:
            return str(exc)
        return None


def _walk(obj: Any, path: Sequence[str]) -> Any:
    for k in path:
        obj = getattr(obj, k)
    return obj


def _ptype(cls: type, path: Sequence[str]) -> int:
    for k in path[:-1]:
        cls = {f.name: f.type for f in dataclasses.fields(cls)}[k]  # type: ignore[assignment]
        if isinstance(cls, str):
            cls = globals()[cls]
    f = {f.name: f for f in dataclasses.fields(cls)}[path[-1]]
    return int(f.metadata.get("ptype", REAL32))


def sitl_config(cfg: SitlConfig, ap: ArduCopterParams) -> SitlConfig:
    """The shared loops' configuration with ArduCopter's values: climb / descent limits
    WPNAV_SPEED_UP / DN, horizontal WPNAV_SPEED, lean ANGLE_MAX, take-off climb WPNAV_SPEED_UP,
    LAND_SPEED, the auto-disarm DISARM_DELAY (after landing and after arming alike), the
    system id MAV_SYSID."""
    pos = dataclasses.replace(cfg.position, z_vel_max_up_m_s=ap.wpnav.speed_up_cm_s / 100.0,
                              z_vel_max_dn_m_s=ap.wpnav.speed_dn_cm_s / 100.0,
                              xy_vel_max_m_s=ap.wpnav.speed_cm_s / 100.0,
                              tilt_max_deg=ap.frame.angle_max_cdeg / 100.0)
    delay = float(ap.arming.disarm_delay_s)
    com = dataclasses.replace(cfg.commander, disarm_land_s=delay, disarm_preflight_s=delay,
                              takeoff_speed_m_s=ap.wpnav.speed_up_cm_s / 100.0,
                              land_speed_m_s=ap.land.speed_cm_s / 100.0)
    link = dataclasses.replace(cfg.link, system_id=ap.frame.sysid)
    return dataclasses.replace(cfg, position=pos, commander=com, link=link)


# ------------------------------------------------------------------------------ personality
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
                        CAPABILITIES, FIRMWARE_STRING)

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


# -------------------------------------------------------------------------------- commander
class ArduCopterCommander(Commander):
    """Arming, modes and auto-disarm as ArduCopter: any mode while disarmed, the position
    modes armed only with a position estimate ("Mode change to GUIDED failed: requires
    position"); arming refused with "PreArm: Need Position Estimate" in them, "Arm: Mode not
    armable" in LAND / RTL; disarm at touch-down in LAND / RTL after MOT_SPOOL_TIME, otherwise
    DISARM_DELAY on the ground; no mode STATUSTEXT; MAV_RESULT_FAILED for what is refused."""

    def __init__(self, cfg: SitlConfig, sitl: ArduPilotSitl, armed: bool = False) -> None:
        super().__init__(cfg, armed=armed, personality=sitl.personality)
        self.sitl = sitl
        self.main, self.sub = MODES[N["STABILIZE"]]
        self.landed = True

    @property
    def system_status(self) -> SystemStatus:
        if self.sitl.clock.t_s < self.sitl.ap.ekf.boot_s:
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
        if self.armed and mode in NEEDS_POSITION and not self.sitl.position_ok:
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
            self.sitl.on_armed()
            return Result.ACCEPTED
        if not landed and not force:  # "do not allow disarm via mavlink if we think we are
            return Result.FAILED       # flying" (AP_Arming_Copter::disarm)
        self._disarm("Disarming motors")
        return Result.ACCEPTED

    def arm_check(self, t: float, landed: bool, tilt_rad: float) -> str:
        """The first failing check as ArduPilot words it ("PreArm: " / "Arm: "), or ""."""
        if t < self.sitl.ap.ekf.boot_s:
            return "PreArm: AHRS: EKF3 not started"
        if self.mode in NOT_ARMABLE:
            return "Arm: Mode not armable"
        if self.mode in NEEDS_POSITION and not self.sitl.position_ok:
            return "PreArm: Need Position Estimate"
        if math.degrees(tilt_rad) > self.sitl.ap.frame.angle_max_cdeg / 100.0:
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
        if not self.armed:
            return
        if not landed:
            self._flown = True
            self._landed_since = None
            return
        if self._landed_since is None:
            self._landed_since = t
        on_ground = t - self._landed_since
        if self.mode in LANDING_MODES and self._flown:
            if on_ground >= self.sitl.ap.arming.spool_time_s:
                self._disarm("")
            return
        delay = self.sitl.ap.arming.disarm_delay_s
        if delay > 0 and on_ground >= delay and self.mode != GUIDED_TAKEOFF:
            self._disarm("")


# ----------------------------------------------------------------------------------- flight


class ArduCopterFlight(FlightControl):
    """The flight modes' ArduCopter rules over the shared loops; the attitude output of every
    mode goes through ``ArduCopterATC`` (:mod:`smc_offboard.autopilots.ardupilot_atc`).

    * Armed on the ground: ARMING_DELAY_SEC (:data:`ARMING_DELAY_S`) at ground idle, then
      MOT_SPOOL_TIME of spool-up with zero throttle and the attitude controller relaxed
      (``zero_throttle_and_relax_ac`` until THROTTLE_UNLIMITED): no thrust, whatever the
      mode, for 2.5 s by default (the shared DataFlash log: take-off 2.5 s after arming).

    * GUIDED / GUIDED_NoGPS on SET_ATTITUDE_TARGET (``angle_control_run``): the thrust is a
      climb-rate stick (0.5 hold, 1 WPNAV_SPEED_UP, 0 WPNAV_SPEED_DN; the vertical loop
      integrates it into an altitude target) or, with GUID_OPTIONS bit 3, the throttle
      (-1..1, below 0 is 0); no target for GUID_TIMEOUT: level at the last heading, hold the
      altitude; landed, only a positive climb rate or thrust takes off.
    * GUIDED on a position / velocity target: the position loop (a velocity target times out
      to zero velocity); landed, nothing moves (NAV_TAKEOFF first, as ArduCopter).
    * STABILIZE: level, throttle stick at its minimum (no thrust); ALT_HOLD / LOITER: level
      (LOITER holds x-y), descend at PILOT_SPEED_DN; LAND: LAND_SPEED below LAND_ALT_LOW,
      LAND_SPEED_HIGH (or WPNAV_SPEED_DN) above.
    """

    def __init__(self, cfg: SitlConfig, vehicle: VehicleParams, sitl: ArduPilotSitl,
                 atc: Any = None) -> None:
        self.sitl = sitl
        self.atc = atc
        super().__init__(cfg, vehicle)
        self.sp_t = -math.inf
        self._z_t = 0.0
        self._timed_out_at: Vec3 | None = None

    def configure(self, cfg: SitlConfig, hover_throttle: float | None = None) -> None:
        """The shared loops, and a vertical loop limited to PILOT_SPEED_UP / DN for the pilot
        modes (ALT_HOLD, LOITER: ``get_pilot_speed_dn``)."""
        super().configure(cfg, hover_throttle)
        ap = self.sitl.ap
        up = ap.pilot.speed_up_cm_s / 100.0
        dn = (ap.pilot.speed_dn_cm_s or ap.pilot.speed_up_cm_s) / 100.0
        self.pos_pilot = PositionControl(dataclasses.replace(
            cfg.position, z_vel_max_up_m_s=up, z_vel_max_dn_m_s=dn), self.vehicle)
        self._pos_auto = self.pos

    @property
    def hover(self) -> float:
        """MOT_THST_HOVER (the attitude controller's), else the model's own hover throttle."""
        h = self.sitl.params.get("MOT_THST_HOVER")
        if h is not None:
            return float(h)
        v = self.vehicle
        return v.mass_kg * v.gravity_m_s2 / self.fs.thrust_n

    def _reset(self) -> None:
        super()._reset()
        self.pos_pilot.reset()
        if self.atc is not None:
            self.atc.reset()

    def update(self, mode: Mode, armed: bool, s: VehicleState, sp: Setpoint | None, dt: float,
               landed: bool) -> Command:
        since = self.sitl.clock.t_s - self.sitl.commander.armed_at_s
        if armed and landed and since < ARMING_DELAY_S + self.sitl.ap.arming.spool_time_s:
            return self._idle(s, quat_from_euler(s.euler_rad))
        if not armed or mode in (GUIDED_TAKEOFF, RTL):
            return super().update(mode, armed, s, sp, dt, landed)
        key = (mode[0], mode[1], armed)
        if key != self._prev:
            self._hold_pos, self._hold_yaw = s.pos_enu_m, s.euler_rad[2]
            self._z_t = s.pos_enu_m[2]
            self._prev = key
            self.takeoff_done = False
            self._reset()
        return self._mode_command(mode, s, quat_from_euler(s.euler_rad), sp, dt, landed)

    def _mode_command(self, mode: Mode, s: VehicleState, q: Quat, sp: Setpoint | None,
                      dt: float, landed: bool) -> Command:
        ap = self.sitl.ap
        main = mode[0]
        level = quat_from_euler((0.0, 0.0, self._hold_yaw))
        pilot_dn = (ap.pilot.speed_dn_cm_s or ap.pilot.speed_up_cm_s) / 100.0
        if main == MainMode.MANUAL:
            return self._idle(s, q) if landed else self._angle(s, q, level, None, 0.0, dt)
        if landed and mode != GUIDED and mode != GUIDED_NOGPS:
            return self._idle(s, q)
        if main in (MainMode.ALTCTL, MainMode.POSCTL):
            self.pos = self.pos_pilot
            try:
                if main == MainMode.ALTCTL:
                    return self._climb(s, q, level, None, -pilot_dn, dt, landed)
                hx, hy, _ = self._hold_pos
                return self._position(s, q, (hx, hy, NAN), (NAN, NAN, -pilot_dn),
                                      (NAN, NAN, NAN), self._hold_yaw, dt, landed)
            finally:
                self.pos = self._pos_auto
        if mode == LAND:
            hx, hy, _ = self._hold_pos
            high = (ap.land.speed_high_cm_s or ap.wpnav.speed_dn_cm_s) / 100.0
            low_alt = ap.land.alt_low_cm / 100.0
            v = ap.land.speed_cm_s / 100.0 if s.pos_enu_m[2] < low_alt else high
            return self._position(s, q, (hx, hy, NAN), (NAN, NAN, -v), (NAN, NAN, NAN),
                                  self._hold_yaw, dt, landed)
        return self._guided(mode, s, q, sp, dt, landed)

    def _guided(self, mode: Mode, s: VehicleState, q: Quat, sp: Setpoint | None, dt: float,
                landed: bool) -> Command:
        ap = self.sitl.ap
        timed_out = self.sitl.clock.t_s - self.sp_t > ap.guided.timeout_s
        if isinstance(sp, AttitudeSetpoint):
            return self._guided_angle(s, q, sp, dt, landed, timed_out)
        if mode == GUIDED_NOGPS or landed:
            return self._idle(s, q)
        if isinstance(sp, PositionSetpoint):
            if all(v != v for v in sp.pos_enu_m) and timed_out:
                if self._timed_out_at is None:
                    self._timed_out_at = s.pos_enu_m
                x, y, z = self._timed_out_at
                return self._position(s, q, (x, y, z), (NAN, NAN, NAN), (NAN, NAN, NAN),
                                      self._hold_yaw, dt, landed)
            self._timed_out_at = None
            return super().update(GUIDED, True, s, sp, dt, landed)
        return self._hold(s, q, dt, landed)

    def _guided_angle(self, s: VehicleState, q: Quat, sp: AttitudeSetpoint, dt: float,
                      landed: bool, timed_out: bool) -> Command:
        ap = self.sitl.ap
        use_thrust = bool(ap.guided.options & GUID_THRUST_AS_THRUST)
        q_t, rates = sp.q_enu_flu, sp.rates_flu_rad_s
        raw = sp.thrust
        if timed_out:
            q_t, rates, use_thrust, raw = quat_from_euler((0.0, 0.0, self._hold_yaw)), (
                0.0, 0.0, 0.0), False, 0.5
        if q_t is not None:
            self._hold_yaw = _yaw(q_t)
        if use_thrust:
            thr = 0.0 if raw != raw else min(max(raw, -1.0), 1.0)
            positive = thr > 0.0
        else:
            climb = climb_rate(raw, ap.wpnav.speed_up_cm_s / 100.0,
                               ap.wpnav.speed_dn_cm_s / 100.0)
            positive = climb > 0.0
        if landed and not positive:
            self._z_t = s.pos_enu_m[2]
            return self._idle(s, q)
        if use_thrust:
            self._z_t = s.pos_enu_m[2]
            return self._angle(s, q, q_t, rates, max(thr, 0.0), dt)
        return self._climb(s, q, q_t, rates, climb, dt, landed)

    def _climb(self, s: VehicleState, q: Quat, q_t: Quat | None, rates: Vec3 | None,
               climb: float, dt: float, landed: bool) -> Command:
        """``set_pos_target_U_from_climb_rate`` + the vertical loop: the altitude target moves
        at ``climb``; throttle = MOT_THST_HOVER (g + a_z) / g (boosted for the tilt by the
        attitude controller)."""
        self._z_t += climb * dt
        z = s.pos_enu_m[2]
        self._z_t = min(max(self._z_t, z - 2.0), z + 2.0)  # the loop's leash
        out = self.pos.update(s.pos_enu_m, s.vel_enu_m_s, q, (NAN, NAN, self._z_t),
                              (NAN, NAN, climb), (NAN, NAN, NAN), self._hold_yaw, dt, landed)
        g = self.vehicle.gravity_m_s2
        throttle = max(self.hover * (out.acc_sp_enu_m_s2[2] + g) / g, 0.0)
        return self._angle(s, q, q_t, rates, throttle, dt)

    def _angle(self, s: VehicleState, q: Quat, q_t: Quat | None, rates: Vec3 | None,
               throttle: float, dt: float) -> Command:
        """The attitude controller on an attitude (+ body-rate feed-forward) or a body-rate
        target and ArduPilot's throttle_out."""
        self.pos_target = None
        if self.atc is not None:
            cmd: Command = self.atc.update(s, dt, attitude_flu=q_t, rates_flu=rates,
                                           throttle=throttle)
            self.target = AttitudeTarget(q_t or q, rates or (0.0, 0.0, 0.0), throttle)
            return cmd
        if q_t is not None:
            rates_sp = self.att.update(q, q_t)
            if rates is not None:
                rates_sp = (rates_sp[0] + rates[0], rates_sp[1] + rates[1],
                            rates_sp[2] + rates[2])
        else:
            rates_sp = rates or (0.0, 0.0, 0.0)
        cos_tilt = math.cos(s.euler_rad[0]) * math.cos(s.euler_rad[1])
        boost = 1.0 / min(max(cos_tilt, 0.5), 1.0)  # AC_AttitudeControl angle boost
        self.target = AttitudeTarget(q_t or q, rates_sp, throttle)
        return Command(min(throttle * boost, 1.0) * self.fs.thrust_n,
                       self.rate.update(s.rates_flu_rad_s, rates_sp, dt, False))

    def _position(self, s: VehicleState, q: Quat, pos: Vec3, vel: Vec3, acc: Vec3, yaw: float,
                  dt: float, landed: bool, yaw_rate: float = NAN) -> Command:
        """The position loop's thrust direction and heading as the attitude target, its
        vertical acceleration as throttle_out = MOT_THST_HOVER (g + a_z) / g (the position
        controller's ``set_throttle_out``, angle-boosted by the attitude controller)."""
        if self.atc is None:
            return super()._position(s, q, pos, vel, acc, yaw, dt, landed, yaw_rate)
        if math.isfinite(yaw):
            self._hold_yaw = yaw
        else:
            yaw = self._hold_yaw
        self.pos_target = PositionTarget(pos, vel, acc, yaw, yaw_rate)
        out = self.pos.update(s.pos_enu_m, s.vel_enu_m_s, q, pos, vel, acc, yaw, dt, landed)
        g = self.vehicle.gravity_m_s2
        throttle = max(self.hover * (out.acc_sp_enu_m_s2[2] + g) / g, 0.0)
        cmd: Command = self.atc.update(s, dt, attitude_flu=out.q_sp, rates_flu=None,
                                       throttle=throttle)
        self.target = AttitudeTarget(out.q_sp, (0.0, 0.0, 0.0), throttle)
        return cmd

    def _idle(self, s: VehicleState, q: Quat) -> Command:
        """Landed / disarmed: ``make_safe_ground_handling`` (motors at idle, no thrust)."""
        self._reset()
        self.pos_target = None
        self.target = AttitudeTarget(q, (0.0, 0.0, 0.0), 0.0)
        return Command(0.0, (0.0, 0.0, 0.0))


def climb_rate(thrust: float, up_m_s: float, down_m_s: float) -> float:
    """SET_ATTITUDE_TARGET's thrust as ArduCopter's climb-rate stick (m/s, up): 0.5 holds,
    1 climbs at WPNAV_SPEED_UP, 0 descends at WPNAV_SPEED_DN, linear between; NaN is 0.5."""
    t = 0.5 if thrust != thrust else min(max(thrust, 0.0), 1.0)
    if t == 0.5:
        return 0.0
    return (t - 0.5) * 2.0 * up_m_s if t > 0.5 else (t - 0.5) * 2.0 * down_m_s


def _yaw(q: Quat) -> float:
    w, x, y, z = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


# ------------------------------------------------------------------------------------- SITL
def make_atc(params_dir: Path, vehicle: VehicleParams) -> tuple[ArduCopterATC,
                                                                  ArduCopterATCGains]:
    """``ArduCopterATC`` with ``params/gains/ardupilot_atc.yaml``."""
    gains = load(params_dir / "gains" / "ardupilot_atc.yaml", ArduCopterATCGains)
    return ArduCopterATC(gains, vehicle), gains


class ArduPilotSitl(Sitl):
    """The SITL as ArduCopter: link 0 a TCP server (SERIAL0, MAV1_*), the ``--out`` UDP links
    MAV2_, MAV3_; the clock starts when the first TCP client connects (ArduPilot SITL waits
    for it); the EKF's timeline (SIM_BOOT_S, SIM_EKF_ORIGIN_S, SIM_EKF_WARMUP_S) decides what
    is sent and what may arm; guided targets, modes, commands and parameters by ArduCopter's
    rules."""

    decode = staticmethod(ml.decode_ardupilot)
    commander: ArduCopterCommander
    flight: ArduCopterFlight

    def __init__(self, cfg: SitlConfig, vehicle: VehicleParams, plant_vehicle: VehicleParams,
                 disturbance: Any, tcp_bind: tuple[str, int], outs: Sequence[tuple[str, int]],
                 x0: Any, *, ap: ArduCopterParams, params_dir: Path = PARAMS_DIR,
                 signing_key: bytes | None = None, **kw: Any) -> None:
        self.ap = ap
        self.personality = ArduCopter()  # type: ignore[assignment]
        cfg = sitl_config(cfg, ap)
        specs = [LinkSpec(f"mav{i + 2}", (tcp_bind[0], 0), out, f"mav{i + 2}")
                 for i, out in enumerate(outs)]
        super().__init__(cfg, vehicle, plant_vehicle, disturbance, specs, x0,
                         signing_key=signing_key, personality=self.personality,  # type: ignore[arg-type]
                         **kw)
        tcp = ml.TcpLink("mav1", tcp_bind, self.sysid, self.compid, signing_key)
        self.links.insert(0, tcp)
        self.profiles.insert(0, "mav1")
        self.streams.insert(0, _streams(self, "mav1"))
        self.tcp = tcp
        atc, gains = make_atc(params_dir, vehicle)
        self.params = ArduParamTable(ap, vehicle, self.counters, gains)  # type: ignore[assignment]
        self.commander = ArduCopterCommander(cfg, self, armed=self.commander.armed)
        self.flight = ArduCopterFlight(cfg, vehicle, self, atc)
        self.position_ok = False
        self.origin_set = False
        self._booted = False
        #: --spawn scenario: the vehicle is flying already, its EKF long warm
        self._warm = bool(kw.get("airborne"))
        self.atc_module = atc is not None

    # ----------------------------------------------------------------------- EKF timeline
    def stream_ready(self, mid: int) -> bool:
        if mid in NEED_POSITION:
            return self.position_ok
        if mid in NEED_ORIGIN:
            return self.origin_set
        return True

    def _timeline(self) -> None:
        t, e, ev = self.clock.t_s, self.ap.ekf, self.commander.events
        if not self._booted and t >= e.boot_s:
            self._booted = True
            for text in ("ArduPilot Ready", "EKF3 IMU0 initialised", "AHRS: EKF3 active",
                         "EKF3 IMU0 tilt alignment complete"):
                ev.append(Event(Severity.INFO, text))
        if not self.origin_set and (t >= e.origin_s or self._warm) and self._booted:
            self.origin_set = True
            ev.append(Event(Severity.INFO, "EKF3 IMU0 origin set"))
            ev.append(Event(Severity.INFO,
                            f"Field Elevation Set: {round(self.home.alt_m):.0f}m"))
            self._send_home()
        if not self.position_ok and (t >= e.warmup_s or self._warm) and self.origin_set:
            self.position_ok = True
            ev.append(Event(Severity.INFO, "EKF3 IMU0 is using GPS"))

    def _send_home(self) -> None:
        tel = self.telemetry()
        h = self.home
        for msg in (ml.encode_gps_global_origin(h.lat_deg, h.lon_deg, h.alt_m, self.clock.t_us),
                    ml.ENCODERS[ml.STREAM_IDS["home_position"]](tel)):
            self._broadcast(msg)

    def on_armed(self) -> None:
        """Arming sets home where the vehicle is: HOME_POSITION and GPS_GLOBAL_ORIGIN again."""
        if self.origin_set:
            self._after_ack.append(ml.encode_gps_global_origin(
                self.home.lat_deg, self.home.lon_deg, self.home.alt_m, self.clock.t_us))
            self._after_ack.append(ml.ENCODERS[ml.STREAM_IDS["home_position"]](self.telemetry()))

    def step(self) -> None:
        self._timeline()
        super().step()

    def _mission_tick(self) -> None:
        """Upload retries only (MISSION_CURRENT is an EXT_STAT stream in ArduPilot)."""
        for r in self.mission.tick(time.monotonic()):
            self._mission_reply(r)

    # -------------------------------------------------------------------------- running
    def wait_for_client(self) -> bool:
        """Block until the TCP client connects ("Waiting for connection", as ArduPilot SITL
        before it boots); False if stopped meanwhile."""
        while not self.stop and self.tcp.client is None:
            try:
                select.select([self.tcp.server], [], [], 0.2)
            except InterruptedError:
                continue
            self.tcp._accept()
        return not self.stop

    def run_realtime(self, speed: float = 1.0, duration_s: float | None = None,
                     spin_us: float | None = None) -> Any:
        if not self.wait_for_client():
            return None
        return super().run_realtime(speed, duration_s, spin_us)

    def run_lockstep(self, duration_s: float | None = None) -> None:
        """Lockstep with the offboard client once its first target has come; before that the
        vehicle boots and its EKF warms up in real time (ArduPilot's clock is its own: the
        client waits for the EKF before it arms and sends targets)."""
        if not self.wait_for_client():
            return
        pacer = Pacer(self.cfg.rates.dt_s, 1.0, spin_s=0.0)
        self._heartbeat()
        self.flush()
        pacer.start()
        end_us = None if duration_s is None else int(duration_s * 1e6)
        while not self.stop and self.setpoints_received == 0 and (
                end_us is None or self.clock.t_us < end_us):
            pacer.wait(self._wait_io, self.cfg.rates.idle_pace_s)
            if self.setpoints_received == 0:
                self.step()
        if not self.stop:
            super().run_lockstep(duration_s)

    # ------------------------------------------------------------------------ streams
    def _defaults(self, profile: str) -> dict[int, int]:
        groups: StreamGroups = getattr(self.ap.streams, profile)
        out = dict.fromkeys(ml.ENCODERS, 0)
        out.update(dict.fromkeys(ml.TRUTH_ENCODERS, 0))
        out[MSG_ID_GPS_GLOBAL_ORIGIN] = 0
        for group, names in GROUP_MESSAGES.items():
            iv = _hz_to_us(float(getattr(groups, group)))
            for n in names:
                mid = ml.STREAM_IDS[n]
                out[mid] = iv if not out[mid] else min(out[mid], iv) if iv else out[mid]
        return out

    def _data_stream(self, link: ml.Link, m: ml.DataStreamIn) -> None:
        """REQUEST_DATA_STREAM: start (at req_message_rate; 0 = no change) or stop a group,
        or all (MAV_DATA_STREAM_ALL, PARAMS excepted); the MAVn_ parameter takes the rate."""
        if m.start and m.rate_hz == 0:
            return
        rate = m.rate_hz if m.start else 0
        i = self.links.index(link)
        profile = self.profiles[i]
        groups = ([g for g in DATA_STREAMS.values()] if m.stream_id == 0
                  else [DATA_STREAMS[m.stream_id]] if m.stream_id in DATA_STREAMS else [])
        for g in groups:
            suffix = StreamGroups.__dataclass_fields__[g].metadata["param"]
            name = f"{profile.upper()}_{suffix}"
            self.params.set(name, float(min(rate, 50)))
        self.ap = self.params.ap  # type: ignore[attr-defined]
        self._apply_stream_defaults()

    def _request_message(self, link: ml.Link, mid: int) -> Result:
        out = self._after_ack
        if mid == ml.MSG_ID_AUTOPILOT_VERSION:
            ident = self.personality.identity
            out.append(ml.encode_autopilot_version(self._uid, ident.capabilities,
                                                   ident.flight_sw_version, GIT_HASH))
            return Result.ACCEPTED
        if mid == MSG_ID_GPS_GLOBAL_ORIGIN:
            if self.origin_set:
                h = self.home
                out.append(ml.encode_gps_global_origin(h.lat_deg, h.lon_deg, h.alt_m,
                                                       self.clock.t_us))
            return Result.ACCEPTED
        if mid == ml.MSG_ID_COMPONENT_METADATA:
            return Result.DENIED
        if not self.stream_ready(mid):
            return Result.ACCEPTED  # (ArduPilot sends nothing it does not have)
        return super()._request_message(link, mid)

    def _set_interval(self, link: ml.Link, msg_id: float, interval: float) -> Result:
        return super()._set_interval(link, msg_id, interval)

    # ------------------------------------------------------------------------- inbound
    def _handle(self, link: ml.Link, src_sys: int, src_comp: int, m: ml.Inbound,
                target_system: int = -1) -> None:
        c = self.commander
        t = self.clock.t_s
        if isinstance(m, ml.SetpointIn):
            sp = m.setpoint
            if c.mode not in GUIDED_MODES or (c.mode == GUIDED_NOGPS
                                              and not isinstance(sp, AttitudeSetpoint)):
                self.counters["SIM_RX_IGNORED"] += 1
                self._lockstep_tick(link)
                return
            if c.mode == GUIDED_TAKEOFF:
                c.enter(GUIDED)  # a target ends the take-off (ModeGuided submode change)
            self.flight.sp_t = t  # type: ignore[attr-defined]
            super()._handle(link, src_sys, src_comp, m, target_system)
            return
        if isinstance(m, ml.GuidedStopIn):
            if c.mode in GUIDED_MODES:  # mode_guided.init(true): hold where it is
                self.setpoint = None
                c.setpoint = None
                self.flight._prev = None
            self._lockstep_tick(link)
            return
        if isinstance(m, ml.SetModeIn):
            if target_system not in (0, self.sysid):
                return
            result = (c.set_ap_mode(t, m.custom_mode) if m.base_mode & CUSTOM_MODE_ENABLED
                      else Result.FAILED)
            link.send(ml.encode_command_ack(ml.mav2.MAVLINK_MSG_ID_SET_MODE, int(result),
                                            src_sys, src_comp))
            self._flush_events()
            return
        if isinstance(m, ml.DataStreamIn):
            self._data_stream(link, m)
            return
        if isinstance(m, ml.TimesyncIn) and m.tc1 == 0 and link is self._stepper:
            # answered as ArduPilot does (GCS_MAVLINK::handle_timesync), nothing else changes;
            # in lockstep it also steps the clock: a client must send no target during
            # GUIDED's NAV_TAKEOFF climb (any target ends it, ModeGuided's set_* switch the
            # sub-mode), and this SITL's clock moves only with what that client sends
            super()._handle(link, src_sys, src_comp, m, target_system)
            self._lockstep_tick(link)
            return
        if isinstance(m, ml.ParamListIn):
            for text in (FIRMWARE_STRING, "Frame: QUAD/PLUS"):
                for msg in ml.encode_statustext(int(Severity.INFO), text):
                    link.send(msg)
            names = self.params.names()
            self._drops()
            for i, name in enumerate(names):
                link.send(self._param_value(name, len(names), i))
            return
        if isinstance(m, ml.ParamReadIn):
            names = self.params.names()
            self._drops()
            name = names[m.index] if 0 <= m.index < len(names) else m.name
            if name in names:
                link.send(self._param_value(name, len(names), names.index(name)))
            return
        if isinstance(m, ml.ParamSetIn):
            self._param_set(link, m)
            return
        super()._handle(link, src_sys, src_comp, m, target_system)

    def _lockstep_tick(self, link: ml.Link) -> None:
        """In lockstep an ignored or refused target still advances the clock (the client
        steps it with every target it sends)."""
        if self.lockstep:
            self._stepper = link
            self.setpoints_received += 1
            for _ in range(self.lockstep_steps):
                self.step()

    def _param_value(self, name: str, count: int, index: int) -> ml.Message:
        value = self.params.get(name)
        return ml.encode_param_value_cast(name, float(value if value is not None else 0.0),
                                          self.params.param_type(name),  # type: ignore[attr-defined]
                                          count, index)

    def _param_set(self, link: ml.Link, m: ml.ParamSetIn) -> None:
        names = self.params.names()
        if m.name not in names:
            return  # ArduPilot: no such parameter, no answer
        why = self.params.set(m.name, m.value)
        if why is None:
            self.ap = self.params.ap  # type: ignore[attr-defined]
            self.cfg = sitl_config(self.cfg, self.ap)
            self.commander.cfg = self.cfg
            self.flight.configure(self.cfg)
            if self.flight.atc is not None and m.name.startswith(("ATC_", "MOT_")):  # type: ignore[attr-defined]
                self.flight.atc, _ = make_atc_from(self.params.atc_gains, self.vehicle)  # type: ignore[attr-defined]
            if m.name.startswith("MAV") and m.name[3:4].isdigit():
                self._apply_stream_defaults()
        else:
            self.commander.events.append(Event(Severity.WARNING, why[-50:]))
        msg = self._param_value(m.name, len(names), names.index(m.name))
        for lk in self.links:
            lk.send(msg)
        self._flush_events()

    # ------------------------------------------------------------------------ commands
    def _command(self, link: ml.Link, m: ml.CommandIn) -> Result:
        c, p, t = self.commander, m.params, self.clock.t_s
        cmd = m.command
        if cmd == 400:  # COMPONENT_ARM_DISARM
            if not math.isfinite(p[0]) or p[0] not in (0.0, 1.0):
                return Result.FAILED
            force = math.isfinite(p[1]) and int(p[1]) == 21196
            return c.arm(t, p[0] == 1.0, force, self.plant.on_ground, self._tilt())
        if cmd == 176:  # DO_SET_MODE: param1 base mode (CUSTOM_MODE_ENABLED), param2 the mode
            if not (math.isfinite(p[0]) and int(p[0]) & CUSTOM_MODE_ENABLED
                    and math.isfinite(p[1])):
                return Result.FAILED
            return c.set_ap_mode(t, int(p[1]))
        if cmd == 22:  # NAV_TAKEOFF: param7 altitude above home (m), GUIDED, armed, landed
            return self._takeoff(p[6], m)
        if cmd == 21:  # NAV_LAND
            return c.set_ap_mode(t, N["LAND"])
        if cmd == 20:  # NAV_RETURN_TO_LAUNCH
            return c.set_ap_mode(t, N["RTL"])
        if cmd in (192, 178, 300, 224):  # DO_REPOSITION, DO_CHANGE_SPEED, missions: not here
            return Result.UNSUPPORTED
        if cmd == 410 and not self.origin_set:  # GET_HOME_POSITION before home: nothing
            return Result.FAILED
        return super()._command(link, m)

    def _takeoff(self, alt: float, m: ml.CommandIn) -> Result:
        """``Mode::do_user_takeoff``: GUIDED, armed, on the ground, a height above where it
        is; climbs at WPNAV_SPEED_UP (COMMAND_INT needs MAV_FRAME_GLOBAL_RELATIVE_ALT)."""
        c = self.commander
        if m.is_int and m.frame not in (3, 6):
            return Result.DENIED
        here = self.cond.estimate(self.clock.t_s, self.plant.x).pos_enu_m[2]
        if (c.mode != GUIDED or not c.armed or not self.plant.on_ground
                or not math.isfinite(alt) or alt <= here):
            return Result.FAILED
        self.flight.takeoff_alt_m = alt
        c.enter(GUIDED_TAKEOFF)
        return Result.ACCEPTED

    def nav_speeds(self) -> _px4.NavSpeeds:
        a = self.ap
        cruise = (a.rtl.speed_cm_s or a.wpnav.speed_cm_s) / 100.0
        return _px4.NavSpeeds(cruise, a.wpnav.speed_up_cm_s / 100.0,
                              a.wpnav.speed_dn_cm_s / 100.0, a.wpnav.speed_up_cm_s / 100.0,
                              a.land.speed_cm_s / 100.0, a.wpnav.radius_cm / 100.0,
                              a.rtl.alt_cm / 100.0, a.rtl.alt_final_cm / 100.0,
                              a.rtl.loit_time_ms / 1000.0)


def make_atc_from(gains: ArduCopterATCGains, vehicle: VehicleParams) -> tuple[
        ArduCopterATC, ArduCopterATCGains]:
    """A new ``ArduCopterATC`` from changed gains (a PARAM_SET of ATC_* / MOT_*)."""
    return ArduCopterATC(gains, vehicle), gains


def _streams(sitl: ArduPilotSitl, profile: str) -> Any:
    from smc_sitl.server import _Streams

    return _Streams(sitl._defaults(profile))
