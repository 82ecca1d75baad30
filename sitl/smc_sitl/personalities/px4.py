"""PX4 as this SITL plays it, per release (1.13, 1.14, 1.15): identity, modes and their HEARTBEAT
flags, the offboard rule and the accepted setpoints, the parameters PX4 has beyond
``params/sitl.yaml``, how commands and mission items are understood, and the return to launch.

Sources (PX4-Autopilot): ``mavlink_main.cpp`` (``send_autopilot_capabilities``, stream
defaults), ``streams/HEARTBEAT.hpp`` (base_mode), ``px4_custom_mode.h``, ``commander``
(DO_SET_MODE, NAV_TAKEOFF, DO_REPOSITION, MISSION_START), ``HealthAndArmingChecks/checks/
offboardCheck.cpp`` (offboard available while the last setpoint is younger than COM_OF_LOSS_T),
``mavlink_receiver.cpp`` (``evaluate_target_ok``, SET_MODE, setpoint handling),
``mavlink_parameters.cpp`` (the parameters QGC cannot do without, ``_HASH_CHECK``),
``navigator`` (mission, RTL). PX4 1.14 removed SET_ACTUATOR_CONTROL_TARGET with the control
allocator: 1.14 and 1.15 ignore it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from smc_offboard.core.params import VehicleParams
from smc_offboard.core.types import Command, Vec4
from smc_offboard.model import allocation
from smc_offboard.wire import flight_modes as fm
from smc_sitl.mission import (
    ACCEPTED,
    FENCE,
    MISSION,
    RALLY,
    UNSUPPORTED,
    UNSUPPORTED_FRAME,
    MissionItem,
)
from smc_sitl.navigator import Leg
from smc_sitl.personalities.traits import ExtraParam, Identity
from smc_sitl.setpoints import ActuatorSetpoint, AttitudeSetpoint, Setpoint
from smc_sitl.status import FORCE_MAGIC, Event, Result, Severity

MainMode = fm.PX4Main
AutoSub = fm.PX4AutoSub
Mode = tuple[MainMode, AutoSub]

#: Releases this SITL can be, and the patch release each reports.
VERSIONS: dict[str, tuple[int, int, int]] = {"1.13": (1, 13, 3), "1.14": (1, 14, 3),
                                              "1.15": (1, 15, 4)}
#: The built-in default: a release that takes SET_ACTUATOR_CONTROL_TARGET.
DEFAULT_VERSION = "1.13"
FIRMWARE_VERSION_TYPE_OFFICIAL = 255

# MAV_PROTOCOL_CAPABILITY bits
_CAP = {"MISSION_FLOAT": 1, "PARAM_FLOAT": 2, "MISSION_INT": 4, "COMMAND_INT": 8,
        "PARAM_ENCODE_BYTEWISE": 16, "FTP": 32, "SET_ATTITUDE_TARGET": 64,
        "SET_POSITION_TARGET_LOCAL_NED": 128, "SET_POSITION_TARGET_GLOBAL_INT": 256,
        "SET_ACTUATOR_TARGET": 1024, "FLIGHT_TERMINATION": 2048, "MAVLINK2": 8192,
        "MISSION_FENCE": 16384, "MISSION_RALLY": 32768}

# MAV_MODE_FLAG
CUSTOM_MODE_ENABLED, TEST_ENABLED, AUTO_ENABLED, GUIDED_ENABLED = 1, 2, 4, 8
STABILIZE_ENABLED, HIL_ENABLED, MANUAL_INPUT_ENABLED, SAFETY_ARMED = 16, 32, 64, 128

#: The modes this SITL flies, with the names PX4 announces them by.
MODE_NAMES: dict[Mode, str] = {
    (MainMode.POSCTL, AutoSub.NONE): "Position",
    (MainMode.OFFBOARD, AutoSub.NONE): "Offboard",
    (MainMode.AUTO, AutoSub.LOITER): "Hold",
    (MainMode.AUTO, AutoSub.LAND): "Land",
    (MainMode.AUTO, AutoSub.TAKEOFF): "Takeoff",
    (MainMode.AUTO, AutoSub.RTL): "Return",
    (MainMode.AUTO, AutoSub.MISSION): "Mission",
}
POSCTL: Mode = (MainMode.POSCTL, AutoSub.NONE)
OFFBOARD: Mode = (MainMode.OFFBOARD, AutoSub.NONE)
HOLD: Mode = (MainMode.AUTO, AutoSub.LOITER)
LAND: Mode = (MainMode.AUTO, AutoSub.LAND)
TAKEOFF: Mode = (MainMode.AUTO, AutoSub.TAKEOFF)
RTL: Mode = (MainMode.AUTO, AutoSub.RTL)
MISSION_MODE: Mode = (MainMode.AUTO, AutoSub.MISSION)
#: Modes whose flight the navigator makes (legs).
NAV_MODES = frozenset({HOLD, RTL, MISSION_MODE})
#: Main modes that need manual control (RC or joystick), which this vehicle never has
#: (``mode_requirements.cpp``: mode_req_manual_control).
MANUAL_MAINS = frozenset({MainMode.MANUAL, MainMode.ALTCTL, MainMode.POSCTL, MainMode.ACRO,
                          MainMode.STABILIZED})
#: Modes PX4 1.14+ will not arm in (mode_req_prevent_arming among the modes flown here).
PREVENT_ARMING = frozenset({LAND, RTL})

# MAV_CMD of mission items understood
NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TIME, NAV_RETURN_TO_LAUNCH = 16, 17, 19, 20
NAV_LAND, NAV_TAKEOFF, DO_CHANGE_SPEED, DO_JUMP = 21, 22, 178, 177
MISSION_COMMANDS = frozenset({NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TIME,
                              NAV_RETURN_TO_LAUNCH, NAV_LAND, NAV_TAKEOFF, DO_CHANGE_SPEED})
#: Fence and rally items PX4 stores (the vehicle does not enforce them here).
FENCE_COMMANDS = frozenset({5001, 5002, 5003, 5004})
RALLY_COMMANDS = frozenset({5100})
# MAV_FRAME
FRAME_GLOBAL, FRAME_MISSION, FRAME_GLOBAL_REL, FRAME_GLOBAL_INT, FRAME_GLOBAL_REL_INT = (
    0, 2, 3, 5, 6)
FRAME_GLOBAL_TERRAIN, FRAME_GLOBAL_TERRAIN_INT = 10, 11
MISSION_FRAMES = frozenset({FRAME_GLOBAL, FRAME_MISSION, FRAME_GLOBAL_REL, FRAME_GLOBAL_INT,
                            FRAME_GLOBAL_REL_INT, FRAME_GLOBAL_TERRAIN,
                            FRAME_GLOBAL_TERRAIN_INT})
AMSL_FRAMES = frozenset({FRAME_GLOBAL, FRAME_GLOBAL_INT})

#: Device ids PX4 SITL's simulated sensors report (CAL_*_ID of a calibrated sensor).
SIM_ACCEL_ID, SIM_GYRO_ID, SIM_MAG_ID = 1310988, 1310988, 197388


#: PX4's sensor rotation enum (``rotation.h``) as (roll, pitch, yaw) in degrees, FRD.
BOARD_ROTATIONS: tuple[tuple[float, float, float], ...] = (
    (0, 0, 0), (0, 0, 45), (0, 0, 90), (0, 0, 135), (0, 0, 180), (0, 0, 225), (0, 0, 270),
    (0, 0, 315), (180, 0, 0), (180, 0, 45), (180, 0, 90), (180, 0, 135), (0, 180, 0),
    (180, 0, 225), (180, 0, 270), (180, 0, 315), (90, 0, 0), (90, 0, 45), (90, 0, 90),
    (90, 0, 135), (270, 0, 0), (270, 0, 45), (270, 0, 90), (270, 0, 135), (0, 90, 0),
    (0, 270, 0))


def encode_version(major: int, minor: int, patch: int,
                   kind: int = FIRMWARE_VERSION_TYPE_OFFICIAL) -> int:
    """flight_sw_version as PX4 encodes it: major << 24 | minor << 16 | patch << 8 | type."""
    return (major << 24) | (minor << 16) | (patch << 8) | kind


@dataclass(frozen=True, slots=True)
class Geo:
    """Home: the origin of the local frame (lat, lon deg, alt m AMSL)."""

    lat_deg: float
    lon_deg: float
    alt_m: float


class PX4:
    """PX4 at one release."""

    autopilot = fm.MAV_AUTOPILOT_PX4

    def __init__(self, version: str = DEFAULT_VERSION) -> None:
        if version not in VERSIONS:
            raise ValueError(f"PX4 version must be one of {', '.join(VERSIONS)}, got {version!r}")
        self.version = version
        self.release = VERSIONS[version]
        #: PX4 <= 1.13 takes SET_ACTUATOR_CONTROL_TARGET; 1.14 removed it.
        self.takes_actuator_controls = self.release[:2] <= (1, 13)
        #: The offboard-loss action parameter: COM_OBL_ACT <= 1.13, COM_OBL_RC_ACT from 1.14.
        self.loss_action_param = "COM_OBL_ACT" if self.takes_actuator_controls else (
            "COM_OBL_RC_ACT")
        #: PX4 1.14+ health and arming checks: any mode while disarmed, the mode's requirements
        #: at arming, the land detector for disarming, an EKF whose local z origin is not the
        #: ground, home set on arming (see :mod:`smc_sitl.autopilot`).
        self.health_checks = self.release[:2] >= (1, 14)

    # ---------------------------------------------------------------------------- identity
    @property
    def identity(self) -> Identity:
        caps = ["MISSION_FLOAT", "PARAM_FLOAT", "MISSION_INT", "COMMAND_INT",
                "PARAM_ENCODE_BYTEWISE", "FTP", "SET_ATTITUDE_TARGET",
                "SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT", "MAVLINK2",
                "MISSION_FENCE", "MISSION_RALLY"]
        if self.takes_actuator_controls:
            caps.append("SET_ACTUATOR_TARGET")
        bits = 0
        for c in caps:
            bits |= _CAP[c]
        return Identity(self.autopilot, encode_version(*self.release), bits,
                        f"PX4 v{'.'.join(map(str, self.release))}")

    # ------------------------------------------------------------------------------- modes
    def mode_name(self, mode: Mode) -> str:
        return MODE_NAMES.get(mode, fm.px4_mode_name(fm.px4_custom_mode(*mode)))

    def custom_mode(self, mode: Mode) -> int:
        return fm.px4_custom_mode(mode[0], mode[1])

    def requested_mode(self, main: int, sub: int) -> Mode | None:
        """The mode a DO_SET_MODE / SET_MODE asks for (commander: AUTO with sub 0 is
        Mission); None if PX4 knows no such mode."""
        try:
            mm = MainMode(main)
        except ValueError:
            return None
        if mm != MainMode.AUTO:
            return mm, AutoSub.NONE
        if sub == 0:
            return mm, AutoSub.MISSION
        try:
            return mm, AutoSub(sub)
        except ValueError:
            return None

    def supported(self, mode: Mode) -> bool:
        return mode in MODE_NAMES

    def base_mode(self, mode: Mode, armed: bool, setpoint: Setpoint | None) -> int:
        """HEARTBEAT base_mode as ``HEARTBEAT.hpp`` builds it from the control-mode flags."""
        flags = CUSTOM_MODE_ENABLED | (SAFETY_ARMED if armed else 0)
        main = mode[0]
        if main in (MainMode.MANUAL, MainMode.ALTCTL, MainMode.POSCTL, MainMode.ACRO,
                    MainMode.STABILIZED):
            flags |= MANUAL_INPUT_ENABLED
            if main != MainMode.ACRO:
                flags |= STABILIZE_ENABLED
        elif main == MainMode.AUTO:
            flags |= AUTO_ENABLED | STABILIZE_ENABLED | GUIDED_ENABLED
        elif main == MainMode.OFFBOARD:
            # attitude control is on unless the setpoints are rates or actuator controls
            attitude = not isinstance(setpoint, ActuatorSetpoint) and not (
                isinstance(setpoint, AttitudeSetpoint) and setpoint.q_enu_flu is None)
            if attitude:
                flags |= STABILIZE_ENABLED
        return flags

    # ---------------------------------------------------------------------------- offboard
    @staticmethod
    def offboard_available(t: float, last_setpoint_t: float | None, loss_t: float) -> bool:
        """``offboardCheck``: the last setpoint is younger than COM_OF_LOSS_T (no minimum
        stream: MAVSDK's offboard.start() sends one setpoint and switches at once)."""
        return last_setpoint_t is not None and t < last_setpoint_t + loss_t

    def accepts(self, sp: Setpoint) -> bool:
        """Whether this release acts on the setpoint: 1.14+ has no actuator-control input, and
        its ``handle_message_set_attitude_target`` takes body rates only with both the roll and
        the pitch rate (else it publishes nothing, not even the offboard signal)."""
        if isinstance(sp, ActuatorSetpoint):
            return self.takes_actuator_controls
        if self.health_checks and isinstance(sp, AttitudeSetpoint) and sp.q_enu_flu is None:
            return all(math.isfinite(r) for r in sp.rates_flu_rad_s[:2])
        return True

    def loss_mode(self, value: int) -> tuple[Mode, str]:
        """The failsafe mode of the offboard-loss action parameter, and how it is said.
        COM_OBL_ACT (<= 1.13): 0 Land, 1 Hold, 2 Return. COM_OBL_RC_ACT (1.14+): 3 Return,
        4 Land, 5 Hold; 0-2 (Position, Altitude, Manual) need RC, which this vehicle does not
        have, and fall back to Land as PX4's failsafe does without manual control."""
        if self.takes_actuator_controls:
            table = {0: (LAND, "landing"), 1: (HOLD, "holding"), 2: (RTL, "returning")}
        else:
            table = {3: (RTL, "returning"), 4: (LAND, "landing"), 5: (HOLD, "holding")}
        return table.get(value, (LAND, "landing"))

    @staticmethod
    def command_for_us(command: int, target_system: int, target_component: int, sysid: int,
                       compid: int) -> bool:
        """``MavlinkReceiver::evaluate_target_ok``: the two capability requests may be
        broadcast (system 0, any component); every other command must name this system and
        this component or component 0."""
        if command in (520, 519):  # REQUEST_AUTOPILOT_CAPABILITIES, REQUEST_PROTOCOL_VERSION
            return target_system in (0, sysid)
        return target_system == sysid and target_component in (0, compid)

    # ------------------------------------------------------------------------------ params
    def extra_params(self, hover_throttle: float) -> list[ExtraParam]:
        """Parameters PX4 has that clients look up (``mavlink_parameters.cpp``'s list of those
        QGC cannot do without, and what MAVSDK / QGC read), with PX4's defaults; the hover
        throttle is the vehicle's real one."""
        p = [
            ExtraParam("MPC_THR_HOVER", round(hover_throttle, 4), False, 0.1, 0.8,
                       doc="hover throttle: thrust scale of the position loop"),
            ExtraParam("MPC_XY_CRUISE", 5.0, False, 3.0, 20.0,
                       doc="horizontal speed in Mission, Return, Hold reposition (m/s)"),
            ExtraParam("NAV_ACC_RAD", 2.0, False, 0.05, 200.0,
                       doc="waypoint acceptance radius (m)"),
            ExtraParam("RTL_RETURN_ALT", 60.0, False, 0.0, 150.0,
                       doc="Return: climb to this height above home (m)"),
            ExtraParam("RTL_DESCEND_ALT", 30.0, False, 2.0, 100.0,
                       doc="Return: descend to this height above home before landing (m)"),
            ExtraParam("RTL_LAND_DELAY", 0.0, False, -1.0, 300.0,
                       doc="Return: hover this long at RTL_DESCEND_ALT, -1 stay (s)"),
            ExtraParam("BAT_LOW_THR", 0.15, False, 0.12, 0.5, doc="low battery: warning"),
            ExtraParam("BAT_CRIT_THR", 0.07, False, 0.05, 0.25, doc="critical battery"),
            ExtraParam("BAT_EMERGEN_THR", 0.05, False, 0.03, 0.1, doc="emergency battery"),
            ExtraParam("CAL_ACC0_ID", SIM_ACCEL_ID, True, doc="0: accelerometer uncalibrated"),
            ExtraParam("CAL_GYRO0_ID", SIM_GYRO_ID, True, doc="0: gyroscope uncalibrated"),
            ExtraParam("CAL_MAG0_ID", SIM_MAG_ID, True, doc="0: magnetometer uncalibrated"),
            ExtraParam("CAL_MAG0_ROT", -1, True, -1, 40, doc="-1 internal"),
        ]
        for i in (1, 2, 3):
            p += [ExtraParam(f"CAL_MAG{i}_ID", 0, True, doc="0: no such sensor"),
                  ExtraParam(f"CAL_MAG{i}_ROT", -1, True, -1, 40)]
        p += [
            ExtraParam("SENS_BOARD_ROT", 0, True, 0, len(BOARD_ROTATIONS) - 1,
                       doc="board rotation (PX4 rotation enum)"),
            ExtraParam("SENS_BOARD_X_OFF", 0.0, False, -180.0, 180.0, doc="deg"),
            ExtraParam("SENS_BOARD_Y_OFF", 0.0, False, -180.0, 180.0, doc="deg"),
            ExtraParam("SENS_BOARD_Z_OFF", 0.0, False, -180.0, 180.0, doc="deg"),
            ExtraParam("SENS_DPRES_OFF", 0.0, False, doc="airspeed sensor offset (Pa)"),
            ExtraParam("TRIG_MODE", 0, True, 0, 4, doc="camera trigger: 0 disabled"),
            ExtraParam("UAVCAN_ENABLE", 0, True, 0, 3, doc="takes effect at reboot"),
            ExtraParam("SYS_PARAM_VER", 1, True),
            ExtraParam("SYS_HITL", 0, True, -1, 2, doc="takes effect at reboot"),
            ExtraParam("SYS_AUTOSTART", 10016, True, 0, 9999999, doc="airframe (reboot)"),
        ]
        if not self.takes_actuator_controls:
            p.append(ExtraParam("COM_OBL_RC_ACT", 0, True, 0, 5,
                                doc="offboard loss: 0-2 (need RC) land, 3 return, 4 land, "
                                    "5 hold"))
        if self.health_checks:
            p += LAND_DETECTOR_PARAMS + EKF_Z_PARAMS + [
                ExtraParam("MC_YAW_WEIGHT", 0.4, False, 0.0, 1.0,
                           doc="attitude control: yaw weight (AttitudeControl.cpp)")]
        return p

    # ----------------------------------------------------------------------------- mission
    def validate_item(self, item: MissionItem) -> int:
        """MAV_MISSION_RESULT for an uploaded item (PX4's mission feasibility, in short)."""
        if item.mission_type == MISSION:
            if item.command not in MISSION_COMMANDS:
                return UNSUPPORTED
            if item.command != DO_CHANGE_SPEED and item.frame not in MISSION_FRAMES:
                return UNSUPPORTED_FRAME
            return ACCEPTED
        if item.mission_type == FENCE:
            return ACCEPTED if item.command in FENCE_COMMANDS else UNSUPPORTED
        if item.mission_type == RALLY:
            return ACCEPTED if item.command in RALLY_COMMANDS else UNSUPPORTED
        return UNSUPPORTED

    @staticmethod
    def _item_enu(item: MissionItem, home: Geo, geodetic_to_enu) -> tuple[float, float, float]:
        """An item's position (ENU about home); NaN x-y where the item has none (0, 0)."""
        if item.frame == FRAME_MISSION or (item.x == 0 and item.y == 0):
            x = y = math.nan
        else:
            e, n, _ = geodetic_to_enu(item.lat_deg, item.lon_deg, home.alt_m)
            x, y = e, n
        z = item.z - home.alt_m if item.frame in AMSL_FRAMES else item.z
        return x, y, z

    def mission_legs(self, items: list[MissionItem], start: int, home: Geo, geodetic_to_enu,
                     speeds: NavSpeeds, landed: bool) -> list[Leg]:
        """The legs of the mission from item ``start`` (PX4 navigator's Mission, in short):
        a vehicle on the ground first climbs to the first item's altitude."""
        legs: list[Leg] = []
        speed = speeds.cruise
        first = True
        for item in items[start:]:
            c, seq = item.command, item.seq
            x, y, z = self._item_enu(item, home, geodetic_to_enu)
            yaw = math.nan
            if math.isfinite(item.param4) and c in (NAV_WAYPOINT, NAV_TAKEOFF, NAV_LOITER_TIME):
                yaw = math.pi / 2 - math.radians(item.param4)  # PX4 yaw deg (NED) -> ENU
            accept = item.param2 if c == NAV_WAYPOINT and item.param2 > 0 else speeds.accept
            if first and landed and c not in (NAV_TAKEOFF, NAV_LAND):
                legs.append(Leg("takeoff", (math.nan, math.nan, z), speeds.takeoff,
                                tag=seq, climb_m_s=speeds.takeoff))
            first = False
            if c == NAV_TAKEOFF:
                legs.append(Leg("takeoff", (math.nan, math.nan, z), speeds.takeoff, yaw,
                                tag=seq, climb_m_s=speeds.takeoff))
            elif c == NAV_WAYPOINT:
                hold = max(item.param1, 0.0)
                legs.append(Leg("goto", (x, y, z), speed, yaw, accept_m=accept,
                                tag=None if hold else seq, climb_m_s=speeds.up,
                                sink_m_s=speeds.down))
                if hold:
                    legs.append(Leg("loiter", hold_s=hold, tag=seq))
            elif c in (NAV_LOITER_TIME, NAV_LOITER_UNLIM):
                hold = max(item.param1, 0.0) if c == NAV_LOITER_TIME else -1.0
                legs.append(Leg("goto", (x, y, z), speed, yaw, accept_m=speeds.accept,
                                climb_m_s=speeds.up, sink_m_s=speeds.down))
                legs.append(Leg("loiter", hold_s=hold, tag=seq))
            elif c == NAV_LAND:
                if math.isfinite(x):
                    legs.append(Leg("goto", (x, y, math.nan), speed, accept_m=speeds.accept))
                legs.append(Leg("land", speed=speeds.land, tag=seq, sink_m_s=speeds.land))
            elif c == NAV_RETURN_TO_LAUNCH:
                legs += self.rtl_legs_from(None, speeds, tag=seq)
                break
            elif c == DO_CHANGE_SPEED:
                if item.param2 > 0 and int(item.param1) in (0, 1):
                    speed = item.param2
                legs.append(Leg("loiter", hold_s=0.0, tag=seq))
        return legs

    def rtl_legs_from(self, alt_now: float | None, speeds: NavSpeeds,
                      tag: int | None = None) -> list[Leg]:
        """Return to launch (navigator ``RTL``): climb to RTL_RETURN_ALT (or stay higher),
        fly home at the cruise speed, descend to RTL_DESCEND_ALT, wait RTL_LAND_DELAY, land."""
        ret = speeds.rtl_return_alt if alt_now is None else max(speeds.rtl_return_alt, alt_now)
        legs = [Leg("goto", (math.nan, math.nan, ret), speeds.cruise, climb_m_s=speeds.up,
                    sink_m_s=speeds.down, accept_m=speeds.accept),
                Leg("goto", (0.0, 0.0, math.nan), speeds.cruise, accept_m=speeds.accept)]
        if ret > speeds.rtl_descend_alt:
            legs.append(Leg("goto", (0.0, 0.0, speeds.rtl_descend_alt), speeds.cruise,
                            climb_m_s=speeds.up, sink_m_s=speeds.down, accept_m=speeds.accept))
        if speeds.rtl_land_delay != 0.0:
            legs.append(Leg("loiter", hold_s=speeds.rtl_land_delay))
        legs.append(Leg("land", (0.0, 0.0, math.nan), speeds.land, tag=tag,
                        sink_m_s=speeds.land))
        return legs


#: PX4 1.15's land-detector parameters (land_detector_params_mc.yaml, mc_pos_control's
#: MPC_THR_MIN / MPC_MANTHR_MIN), 1.14+ only.
LAND_DETECTOR_PARAMS = [
    ExtraParam("LNDMC_TRIG_TIME", 1.0, False, 0.1, 10.0, doc="land detector trigger time (s)"),
    ExtraParam("LNDMC_Z_VEL_MAX", 0.25, False, 0.0, 10.0, doc="landed: vertical speed (m/s)"),
    ExtraParam("LNDMC_XY_VEL_MAX", 1.5, False, 0.0, 10.0, doc="landed: horizontal speed"),
    ExtraParam("LNDMC_ROT_MAX", 20.0, False, 0.0, 360.0, doc="landed: roll-pitch rate (deg/s)"),
    ExtraParam("MPC_THR_MIN", 0.12, False, 0.05, 1.0, doc="minimum collective thrust"),
    ExtraParam("MPC_MANTHR_MIN", 0.08, False, 0.0, 1.0, doc="minimum manual thrust"),
]
#: The local-position z origin of PX4 1.14+ SIH (EKF2 on baro and GPS): LOCAL_POSITION_NED z
#: starts SIM_LPOS_Z0 below the vehicle's true height (NED +) and drifts at SIM_LPOS_ZDRIFT
#: while disarmed; 0 / 0: the origin is the ground (the shared 1.15 SIH logs: +1.85 m at arming,
#: +0.97 ... +3.30 m before).
EKF_Z_PARAMS = [
    ExtraParam("SIM_LPOS_Z0", 1.85, False, -100.0, 100.0,
               doc="local z of the ground at boot, NED (m); 0: origin on the ground"),
    ExtraParam("SIM_LPOS_ZDRIFT", 0.02, False, -1.0, 1.0,
               doc="drift of the local z origin while disarmed (m/s, at most 1 m)"),
]


@dataclass(frozen=True, slots=True)
class NavSpeeds:
    """The speeds and heights the navigator flies with (from parameters)."""

    cruise: float
    up: float
    down: float
    takeoff: float
    land: float
    accept: float
    rtl_return_alt: float
    rtl_descend_alt: float
    rtl_land_delay: float


# ----------------------------------------------------------------------------- allocator
def _desaturate(base: Vec4, dirn: Vec4, top: float, reduce_only: bool = False) -> float:
    """Gain k (<= 1 on ``dirn``'s own share, as PX4's ``desaturateActuators``, simplified):
    the largest share of ``dirn`` in [0, 1] (or the smallest shift along it when
    ``reduce_only``) that keeps ``base + k dirn`` within [0, top]."""
    k = 1.0
    for b, d in zip(base, dirn, strict=True):
        if d > 0.0 and b + d > top:
            k = min(k, max(0.0, (top - b) / d))
        elif d < 0.0 and b + d < 0.0:
            k = min(k, max(0.0, b / -d))
    return k


def _axpy(a: Vec4, k: float, b: Vec4) -> Vec4:
    return (a[0] + k * b[0], a[1] + k * b[1], a[2] + k * b[2], a[3] + k * b[3])


def allocate_airmode_off(cmd: Command, vehicle: VehicleParams) -> Command:
    """PX4's control allocator with MC_AIRMODE 0 (``ControlAllocationSequentialDesaturation::
    mixAirmodeDisabled``): thrust is never raised to make room for torque. The collective is
    first lowered (only) until no rotor is above full speed, then roll, then pitch are cut
    until no rotor is below zero or above full, then yaw likewise: at zero thrust every rotor
    stops and there is no torque at all (the shared 1.15 SIH logs: all four motors 0 whenever
    the thrust setpoint was 0). Returns the (T, tau) the rotors then give."""
    top = vehicle.omega_max_rad_s ** 2
    t = min(max(cmd.thrust_n, 0.0), vehicle.max_thrust_n)
    tx, ty, tz = cmd.torque_flu_nm
    base = allocation.inverse((t, 0.0, 0.0, 0.0), vehicle)
    roll = allocation.inverse((0.0, tx, 0.0, 0.0), vehicle)
    pitch = allocation.inverse((0.0, 0.0, ty, 0.0), vehicle)
    yaw = allocation.inverse((0.0, 0.0, 0.0, tz), vehicle)
    over = max(_axpy(_axpy(base, 1.0, roll), 1.0, pitch)) - top
    if over > 0.0:  # lower the collective only
        base = _axpy(base, -min(over, base[0]) / base[0], base) if base[0] > 0.0 else base
    base = _axpy(base, _desaturate(_axpy(base, 1.0, pitch), roll, top), roll)
    base = _axpy(base, _desaturate(base, pitch, top), pitch)
    out = _axpy(base, _desaturate(base, yaw, top), yaw)
    ft, fx, fy, fz = allocation.forward(out, vehicle)
    return Command(ft, (fx, fy, fz))


# ------------------------------------------------------------------------------- commands
def _finite(*v: float) -> bool:
    return all(math.isfinite(x) for x in v)


def handle_command(vehicle, m):  # noqa: ANN001, ANN201, C901 - one table of PX4's commands
    """PX4's answer to the flight commands (commander / navigator semantics); None for a
    command that is not one of them (the MAVLink service answers the protocol ones).
    ``vehicle`` is the :class:`smc_sitl.vehicle.Vehicle`; ``m`` a
    :class:`smc_sitl.mavlink_inbound.CommandIn`."""
    p = m.params
    c = vehicle.commander
    t = vehicle.clock.t_s
    cmd = m.command
    if cmd == 400:  # COMPONENT_ARM_DISARM
        if not math.isfinite(p[0]) or p[0] not in (0.0, 1.0):
            return Result.DENIED
        force = math.isfinite(p[1]) and int(p[1]) == FORCE_MAGIC
        return c.arm(t, p[0] == 1.0, force, vehicle.plant.on_ground, vehicle.tilt())
    if cmd == 176:  # DO_SET_MODE: param1 base mode (custom bit), param2 main, param3 sub
        if not (math.isfinite(p[0]) and int(p[0]) & CUSTOM_MODE_ENABLED
                and math.isfinite(p[1])):
            return Result.DENIED
        sub = int(p[2]) if math.isfinite(p[2]) else 0
        return c.set_mode(t, int(p[1]), sub)
    if cmd == NAV_LAND:
        return c.set_mode(t, MainMode.AUTO, AutoSub.LAND)
    if cmd == NAV_RETURN_TO_LAUNCH:
        return c.set_mode(t, MainMode.AUTO, AutoSub.RTL)
    if cmd == NAV_TAKEOFF:
        # accepted armed or not: a switch to Takeoff (QGC sends it, then arms); param7 is the
        # altitude AMSL (NaN: MIS_TAKEOFF_ALT)
        # (navigator Takeoff: an altitude below here + MIS_TAKEOFF_ALT is raised to that)
        alt = None
        if math.isfinite(p[6]):
            here = vehicle.cond.estimate(t, vehicle.plant.x).pos_enu_m[2]
            least = here + vehicle.cfg.commander.takeoff_alt_m
            alt = p[6] - vehicle.home.alt_m
            if alt < least:
                if alt < least - 0.1:
                    c.events.append(_event(f"Using minimum takeoff altitude: {least:.2f} m"))
                alt = least
        r = c.set_mode(t, MainMode.AUTO, AutoSub.TAKEOFF)
        if r == Result.ACCEPTED:
            vehicle.flight.takeoff_alt_m = alt
        return r
    if cmd == 192:  # DO_REPOSITION
        flags = int(p[1]) if math.isfinite(p[1]) else 0
        if not flags & 1 or flags & ~1:  # MAV_DO_REPOSITION_FLAGS_CHANGE_MODE only
            return Result.UNSUPPORTED
        r = c.set_mode(t, MainMode.AUTO, AutoSub.LOITER)
        if r != Result.ACCEPTED:
            return r
        if c.armed and not vehicle.plant.on_ground:
            vehicle.start_legs([reposition_leg(vehicle, m)])
        return r
    if cmd == DO_CHANGE_SPEED:
        kind = int(p[0]) if math.isfinite(p[0]) else 1
        if kind in (0, 1) and math.isfinite(p[1]):
            if p[1] > 0.0:
                vehicle.set_cruise_speed(float(p[1]))
            elif p[1] == -2.0:
                vehicle.set_cruise_speed(None)
        return Result.ACCEPTED
    if cmd == 300:  # MISSION_START: param1 first item
        if not c.mission_available:
            c.events.append(_event("Mission start denied! No valid mission"))
            return Result.DENIED
        first = int(p[0]) if math.isfinite(p[0]) else -1
        if 0 <= first < len(vehicle.mission.mission):
            vehicle.mission.current = first
        return c.set_mode(t, MainMode.AUTO, AutoSub.MISSION)
    if cmd == 224:  # DO_SET_MISSION_CURRENT
        seq = int(p[0]) if math.isfinite(p[0]) else -1
        if not 0 <= seq < len(vehicle.mission.mission):
            return Result.DENIED
        vehicle.mission_set_current(seq)
        return Result.ACCEPTED
    return None


def _event(text: str) -> Event:
    return Event(Severity.CRITICAL, text)


def reposition_leg(vehicle, m) -> Leg:  # noqa: ANN001
    """DO_REPOSITION's target as a leg: lat / lon (COMMAND_INT degE7 x, y; COMMAND_LONG
    degrees; 0 or NaN: stay), altitude AMSL (or above home in a relative frame), ground speed
    param1 (-1: cruise), yaw param4 (NaN: keep)."""
    p = m.params
    if m.is_int:
        lat, lon = p[4] * 1e-7, p[5] * 1e-7
        frame = m.frame
    else:
        lat, lon = p[4], p[5]
        frame = FRAME_GLOBAL
    home = vehicle.home
    s = vehicle.cond.estimate(vehicle.clock.t_s, vehicle.plant.x)
    x, y, z = s.pos_enu_m
    if _finite(lat, lon) and not (lat == 0.0 and lon == 0.0):
        x, y, _ = vehicle.enu_of(lat, lon, home.alt_m)
    if math.isfinite(p[6]):
        z = p[6] - home.alt_m if frame in AMSL_FRAMES else p[6]
    yaw = math.pi / 2 - p[3] if math.isfinite(p[3]) else s.euler_rad[2]
    sp = vehicle.nav_speeds()
    speed = p[0] if math.isfinite(p[0]) and p[0] > 0.0 else sp.cruise
    return Leg("goto", (x, y, z), speed, yaw, accept_m=sp.accept, climb_m_s=sp.up,
               sink_m_s=sp.down)
