"""ArduCopter's MAVLink service: guided targets, modes, commands and parameters by ArduCopter's
rules, stream groups (REQUEST_DATA_STREAM, the MAVn_ parameters), and what the EKF timeline
withholds.

Sources (ArduPilot): ``GCS_MAVLink_Copter.cpp`` (``vehicle_system_status``;
``handle_message_set_attitude_target``: :func:`smc_sitl.mavlink_decode.decode_ardupilot`),
``GCS_Common.cpp`` (REQUEST_DATA_STREAM, SET_MESSAGE_INTERVAL, ``handle_timesync``),
``GCS_Param.cpp`` (PARAM_VALUE: the value as a float of the declared type, no hash),
``Mode::do_user_takeoff``. Defaults and the EKF timeline are the shared log's (its PARM
records, STATUSTEXTs and first messages).
"""

from __future__ import annotations

import math
from typing import Any, cast

from smc_offboard.autopilots.ardupilot_atc import ArduCopterATC
from smc_sitl.mavlink_decode import decode_ardupilot
from smc_sitl.mavlink_dialect import (
    MSG_ID_COMPONENT_METADATA,
    Message,
    mav2,
)
from smc_sitl.mavlink_encode import (
    encode_command_ack,
    encode_gps_global_origin,
    encode_param_value_cast,
    encode_statustext,
)
from smc_sitl.mavlink_inbound import (
    CommandIn,
    DataStreamIn,
    GuidedStopIn,
    Inbound,
    ParamReadIn,
    ParamSetIn,
    SetModeIn,
    SetpointIn,
    TimesyncIn,
)
from smc_sitl.mavlink_link import Link, TcpLink
from smc_sitl.mavlink_streams import ENCODERS, STREAM_IDS, TRUTH_ENCODERS
from smc_sitl.personalities.ardupilot.commander import ArduCopterCommander
from smc_sitl.personalities.ardupilot.ekf import EkfTimeline
from smc_sitl.personalities.ardupilot.flight import ArduCopterFlight
from smc_sitl.personalities.ardupilot.outputs import ArduSnapshots
from smc_sitl.personalities.ardupilot.params import (
    ArduCopterParams,
    ArduParamTable,
    StreamGroups,
    sitl_config,
)
from smc_sitl.personalities.ardupilot.personality import (
    CUSTOM_MODE_ENABLED,
    FIRMWARE_STRING,
    GUIDED,
    GUIDED_MODES,
    GUIDED_NOGPS,
    GUIDED_TAKEOFF,
    N,
)
from smc_sitl.service import MavlinkService
from smc_sitl.setpoints import AttitudeSetpoint
from smc_sitl.status import FORCE_MAGIC, Event, Result, Severity
from smc_sitl.streams import hz_to_us
from smc_sitl.vehicle import Vehicle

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
NEED_POSITION = frozenset({STREAM_IDS["local_position_ned"],
                           STREAM_IDS["global_position_int"],
                           STREAM_IDS["position_target_local_ned"]})
#: Withheld until the EKF has an origin ("EKF3 IMU0 origin set").
MSG_ID_GPS_GLOBAL_ORIGIN = mav2.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN
NEED_ORIGIN = frozenset({STREAM_IDS["home_position"], MSG_ID_GPS_GLOBAL_ORIGIN})


class ArduService(MavlinkService):
    """The links as ArduCopter serves them: link 0 the TCP server (SERIAL0, MAV1_*), then the
    ``--out`` UDP links (MAV2_, MAV3_)."""

    decode = staticmethod(decode_ardupilot)

    def __init__(self, vehicle: Vehicle, tcp: TcpLink, outs: list[Link],
                 counters: dict[str, int], ekf: EkfTimeline, **kw: Any) -> None:
        self.table = cast(ArduParamTable, vehicle.params)
        self.commander = cast(ArduCopterCommander, vehicle.commander)
        self.flight = cast(ArduCopterFlight, vehicle.flight)
        self.tcp, self.ekf = tcp, ekf
        super().__init__(vehicle, [tcp, *outs], [f"mav{i + 1}" for i in range(len(outs) + 1)],
                         counters, **kw)
        self.snapshots = ArduSnapshots(vehicle, counters)

    @property
    def ap(self) -> ArduCopterParams:
        return self.table.ap

    # ----------------------------------------------------------------------- EKF timeline
    def timeline(self) -> None:
        """The EKF's progress before a plant period (the origin: home sent)."""
        v = self.vehicle
        if self.ekf.update(v.clock.t_s, self.ap.ekf, v.home.alt_m, v.commander.events):
            self._send_home()

    def stream_ready(self, mid: int) -> bool:
        if mid in NEED_POSITION:
            return self.ekf.position_ok
        if mid in NEED_ORIGIN:
            return self.ekf.origin_set
        return True

    def _send_home(self) -> None:
        tel = self.snapshots.telemetry()
        v = self.vehicle
        h = v.home
        for msg in (encode_gps_global_origin(h.lat_deg, h.lon_deg, h.alt_m, v.clock.t_us),
                    ENCODERS[STREAM_IDS["home_position"]](tel)):
            self.broadcast(msg)

    def on_armed(self) -> None:
        """Arming sets home where the vehicle is: HOME_POSITION and GPS_GLOBAL_ORIGIN again."""
        if self.ekf.origin_set:
            v = self.vehicle
            self.after_ack.append(encode_gps_global_origin(
                v.home.lat_deg, v.home.lon_deg, v.home.alt_m, v.clock.t_us))
            self.after_ack.append(
                ENCODERS[STREAM_IDS["home_position"]](self.snapshots.telemetry()))

    def mission_tick(self) -> None:
        """Upload retries only (MISSION_CURRENT is an EXT_STAT stream in ArduPilot)."""
        self.missions.retries()

    # ---------------------------------------------------------------------------- streams
    def defaults(self, profile: str) -> dict[int, int]:
        groups: StreamGroups = getattr(self.ap.streams, profile)
        out = dict.fromkeys(ENCODERS, 0)
        del out[STREAM_IDS["actuator_control_target"]]  # ArduPilot has no such stream
        out.update(dict.fromkeys(TRUTH_ENCODERS, 0))
        out[MSG_ID_GPS_GLOBAL_ORIGIN] = 0
        for group, names in GROUP_MESSAGES.items():
            iv = hz_to_us(float(getattr(groups, group)))
            for n in names:
                mid = STREAM_IDS[n]
                out[mid] = iv if not out[mid] else min(out[mid], iv) if iv else out[mid]
        return out

    def _data_stream(self, link: Link, m: DataStreamIn) -> None:
        """REQUEST_DATA_STREAM: start (at req_message_rate; 0 = no change) or stop a group,
        or all (MAV_DATA_STREAM_ALL, PARAMS excepted); the MAVn_ parameter takes the rate."""
        if m.start and m.rate_hz == 0:
            return
        rate = m.rate_hz if m.start else 0
        profile = self.profiles[self.links.index(link)]
        groups = ([g for g in DATA_STREAMS.values()] if m.stream_id == 0
                  else [DATA_STREAMS[m.stream_id]] if m.stream_id in DATA_STREAMS else [])
        for g in groups:
            suffix = StreamGroups.__dataclass_fields__[g].metadata["param"]
            self.table.set(f"{profile.upper()}_{suffix}", float(min(rate, 50)))
        self.apply_stream_defaults()

    def request_message(self, link: Link, mid: int) -> Result:
        out = self.after_ack
        v = self.vehicle
        if mid == MSG_ID_GPS_GLOBAL_ORIGIN:
            if self.ekf.origin_set:
                h = v.home
                out.append(encode_gps_global_origin(h.lat_deg, h.lon_deg, h.alt_m,
                                                    v.clock.t_us))
            return Result.ACCEPTED
        if mid == MSG_ID_COMPONENT_METADATA:
            return Result.DENIED
        if not self.stream_ready(mid):
            return Result.ACCEPTED  # (ArduPilot sends nothing it does not have)
        return super().request_message(link, mid)

    # ---------------------------------------------------------------------------- inbound
    def handle(self, link: Link, src_sys: int, src_comp: int, m: Inbound,
               target_system: int = -1) -> None:
        c = self.commander
        if isinstance(m, SetpointIn):
            sp = m.setpoint
            if c.mode not in GUIDED_MODES or (c.mode == GUIDED_NOGPS
                                              and not isinstance(sp, AttitudeSetpoint)):
                self.counters["SIM_RX_IGNORED"] += 1
                self._lockstep_tick(link)
                return
            if c.mode == GUIDED_TAKEOFF:
                c.enter(GUIDED)  # a target ends the take-off (ModeGuided submode change)
            self.flight.sp_t = self.vehicle.clock.t_s
        elif isinstance(m, GuidedStopIn):
            if c.mode in GUIDED_MODES:  # mode_guided.init(true): hold where it is
                self.vehicle.setpoint = None
                c.setpoint = None
                self.flight._prev = None
            self._lockstep_tick(link)
            return
        elif isinstance(m, SetModeIn):
            if target_system not in (0, self.sysid):
                return
            result = (c.set_ap_mode(self.vehicle.clock.t_s, m.custom_mode)
                      if m.base_mode & CUSTOM_MODE_ENABLED else Result.FAILED)
            link.send(encode_command_ack(mav2.MAVLINK_MSG_ID_SET_MODE, int(result),
                                         src_sys, src_comp))
            self.flush_events()
            return
        elif isinstance(m, DataStreamIn):
            self._data_stream(link, m)
            return
        elif isinstance(m, TimesyncIn) and m.tc1 == 0 and link is self.stepper:
            # answered as ArduPilot does (GCS_MAVLINK::handle_timesync), nothing else changes;
            # in lockstep it also steps the clock: a client must send no target during
            # GUIDED's NAV_TAKEOFF climb (any target ends it, ModeGuided's set_* switch the
            # sub-mode), and this SITL's clock moves only with what that client sends
            super().handle(link, src_sys, src_comp, m, target_system)
            self._lockstep_tick(link)
            return
        super().handle(link, src_sys, src_comp, m, target_system)

    def _lockstep_tick(self, link: Link) -> None:
        """In lockstep an ignored or refused target still advances the clock (the client
        steps it with every target it sends)."""
        if self.lockstep:
            self.stepper = link
            self.setpoints_received += 1
            for _ in range(self.lockstep_steps):
                self.advance()

    # ----------------------------------------------------------------------------- params
    def param_list(self, link: Link) -> None:
        """The firmware and frame STATUSTEXTs, then every parameter (no hash)."""
        for text in (FIRMWARE_STRING, "Frame: QUAD/PLUS"):
            for msg in encode_statustext(int(Severity.INFO), text):
                link.send(msg)
        names = self.table.names()
        self.drops()
        for i, name in enumerate(names):
            link.send(self.param_value(name, len(names), i))

    def param_read(self, link: Link, m: ParamReadIn) -> None:
        names = self.table.names()
        self.drops()
        name = names[m.index] if 0 <= m.index < len(names) else m.name
        if name in names:
            link.send(self.param_value(name, len(names), names.index(name)))

    def param_value(self, name: str, count: int, index: int) -> Message:
        value = self.table.get(name)
        return encode_param_value_cast(name, float(value if value is not None else 0.0),
                                       self.table.param_type(name), count, index)

    def param_set(self, m: ParamSetIn) -> None:
        names = self.table.names()
        if m.name not in names:
            return  # ArduPilot: no such parameter, no answer
        why = self.table.set(m.name, m.value)
        v = self.vehicle
        if why is None:
            v.reconfigure(sitl_config(v.cfg, self.ap))
            if self.flight.atc is not None and m.name.startswith(("ATC_", "MOT_")):
                self.flight.atc = ArduCopterATC(self.table.atc_gains, v.model)  # new gains
            if m.name.startswith("MAV") and m.name[3:4].isdigit():
                self.apply_stream_defaults()
        else:
            v.commander.events.append(Event(Severity.WARNING, why[-50:]))
        self.broadcast(self.param_value(m.name, len(names), names.index(m.name)))
        self.flush_events()

    # --------------------------------------------------------------------------- commands
    def command(self, link: Link, m: CommandIn) -> Result:
        v = self.vehicle
        c, p, t = self.commander, m.params, v.clock.t_s
        cmd = m.command
        if cmd == 400:  # COMPONENT_ARM_DISARM
            if not math.isfinite(p[0]) or p[0] not in (0.0, 1.0):
                return Result.FAILED
            force = math.isfinite(p[1]) and int(p[1]) == FORCE_MAGIC
            return c.arm(t, p[0] == 1.0, force, v.plant.on_ground, v.tilt())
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
        if cmd == 410 and not self.ekf.origin_set:  # GET_HOME_POSITION before home: nothing
            return Result.FAILED
        return super().command(link, m)

    def _takeoff(self, alt: float, m: CommandIn) -> Result:
        """``Mode::do_user_takeoff``: GUIDED, armed, on the ground, a height above where it
        is; climbs at WPNAV_SPEED_UP (COMMAND_INT needs MAV_FRAME_GLOBAL_RELATIVE_ALT)."""
        c, v = self.commander, self.vehicle
        if m.is_int and m.frame not in (3, 6):
            return Result.DENIED
        here = v.cond.estimate(v.clock.t_s, v.plant.x).pos_enu_m[2]
        if (c.mode != GUIDED or not c.armed or not v.plant.on_ground
                or not math.isfinite(alt) or alt <= here):
            return Result.FAILED
        self.flight.takeoff_alt_m = alt
        c.enter(GUIDED_TAKEOFF)
        return Result.ACCEPTED
