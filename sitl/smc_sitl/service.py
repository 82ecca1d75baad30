"""The MAVLink service: what comes in on the links is dispatched (setpoints, commands, modes,
missions, FTP, parameters, time sync), what goes out is scheduled (HEARTBEAT, the telemetry
streams in simulated time, STATUSTEXT of the commander's events).

Conditions (:mod:`smc_sitl.conditions`) sit at the link's edges; in lockstep each accepted
setpoint advances ``SIM_LS_STEPS`` plant periods (:attr:`MavlinkService.advance`). What is
PX4's (accepted setpoints, command semantics) is asked of the personality
(:mod:`smc_sitl.personalities.px4`); the mission store and protocol (:mod:`smc_sitl.mission`)
and FTP (:mod:`smc_sitl.ftp`) know no autopilot.
"""

from __future__ import annotations

import math
import struct
import sys
import time
import traceback
import zlib
from collections.abc import Callable

from smc_sitl import ftp, mavlink_decode
from smc_sitl.mavlink_decode import target_system_of
from smc_sitl.mavlink_dialect import (
    MSG_ID_AUTOPILOT_VERSION,
    MSG_ID_COMPONENT_METADATA,
    MSG_ID_HEARTBEAT,
    MSG_ID_MISSION_CURRENT,
    MSG_ID_PROTOCOL_VERSION,
    Message,
    mav2,
)
from smc_sitl.mavlink_encode import (
    encode_autopilot_version,
    encode_command_ack,
    encode_component_metadata,
    encode_ftp,
    encode_heartbeat,
    encode_message_interval,
    encode_param_value,
    encode_ping,
    encode_protocol_version,
    encode_statustext,
    encode_timesync,
)
from smc_sitl.mavlink_inbound import (
    BadInputError,
    CommandIn,
    FtpIn,
    Inbound,
    MissionIn,
    ParamListIn,
    ParamReadIn,
    ParamSetIn,
    PingIn,
    SetModeIn,
    SetpointIn,
    TimesyncIn,
)
from smc_sitl.mavlink_link import Link
from smc_sitl.mavlink_streams import ENCODERS, STREAM_IDS, TRUTH_ENCODERS
from smc_sitl.mission_service import MissionService
from smc_sitl.personalities import px4
from smc_sitl.snapshots import Snapshots
from smc_sitl.status import Event, Result, Severity
from smc_sitl.streams import StreamSchedule, hz_to_us
from smc_sitl.vehicle import Vehicle

# MAV_CMD numbers handled here
CMD_DO_SET_MODE = 176
CMD_GET_HOME_POSITION = 410
CMD_GET_MESSAGE_INTERVAL = 510
CMD_SET_MESSAGE_INTERVAL = 511
CMD_REQUEST_MESSAGE = 512
CMD_REQUEST_PROTOCOL_VERSION = 519
CMD_REQUEST_AUTOPILOT_CAPABILITIES = 520

#: Read-only counters exposed in the parameter table (and reported by STATUSTEXT).
#: SIM_RX_MAV1 counts MAVLink 1 frames read (not dropped); SIM_RX_IGNORED setpoints this PX4
#: release does not take (SET_ACTUATOR_CONTROL_TARGET on 1.14+).
COUNTERS = ("SIM_RX_NOTMAV", "SIM_RX_MAV1", "SIM_RX_UNKNOWN", "SIM_RX_BADSIG", "SIM_RX_TRUNC",
            "SIM_RX_OTHERSYS", "SIM_RX_REJECTED", "SIM_RX_DROPPED", "SIM_INT_ERRORS",
            "SIM_RX_IGNORED")
#: The parameter-set hash PX4 sends first (QGroundControl's cache check).
HASH_PARAM = "_HASH_CHECK"


class MavlinkService:
    """The links of one vehicle: inbound dispatch, commands, streams, events."""

    #: Parsed message -> inbound value (a personality's SITL may read its setpoints by its
    #: own rules, :func:`smc_sitl.mavlink_decode.decode_ardupilot`).
    decode = staticmethod(mavlink_decode.decode)

    def __init__(self, vehicle: Vehicle, links: list[Link], profiles: list[str],
                 counters: dict[str, int], *, lockstep: bool = False,
                 lockstep_steps: int | None = None) -> None:
        self.vehicle = vehicle
        self.snapshots = Snapshots(vehicle, counters)
        self.links, self.profiles = links, profiles
        self.counters = counters
        cfg = vehicle.cfg
        self.sysid, self.compid = cfg.link.system_id, cfg.link.component_id
        self.streams = [StreamSchedule(self.defaults(p)) for p in profiles]
        self.lockstep = lockstep
        self.lockstep_steps = lockstep_steps or cfg.rates.lockstep_steps
        #: One plant period of the whole vehicle (the scheduler's step), for lockstep.
        self.advance: Callable[[], None] = lambda: None
        #: The link whose setpoints step the clock in lockstep.
        self.stepper: Link | None = None
        self.setpoints_received = 0
        self.after_ack: list[Message] = []
        self._next_heartbeat_us = 0
        self._reported_drops = 0
        self._last_report_wall = 0.0
        self.last_reject = ""
        self._statustext_id = 0
        self.missions = MissionService(vehicle, links)
        self._uid = zlib.crc32(repr(cfg.link).encode())

    def defaults(self, profile: str) -> dict[int, int]:
        """The default stream intervals of a link profile (microseconds, 0 off)."""
        rates = getattr(self.vehicle.cfg.streams, profile).as_dict()
        out = {STREAM_IDS[k]: hz_to_us(v) for k, v in rates.items()}
        out.update(dict.fromkeys(TRUTH_ENCODERS, 0))  # ground truth: off until asked for
        if not self.vehicle.personality.takes_actuator_controls:
            # PX4 1.14 removed actuator_controls and its ACTUATOR_CONTROL_TARGET stream (#20837)
            del out[STREAM_IDS["actuator_control_target"]]
        return out

    def apply_stream_defaults(self) -> None:
        """New default rates (a PARAM_SET): streams that changed take them now."""
        for st, profile in zip(self.streams, self.profiles, strict=True):
            new = self.defaults(profile)
            for mid, iv in new.items():
                if st.default_us[mid] != iv:
                    st.default_us[mid] = iv
                    st.set(mid, iv, self.vehicle.clock.t_us)

    # ---------------------------------------------------------------------------- outbound
    def close(self) -> None:
        for link in self.links:
            link.close()

    def flush(self) -> None:
        """Send what every link has queued."""
        for link in self.links:
            link.flush()

    def broadcast(self, msg: Message) -> None:
        for link in self.links:
            link.send(msg)

    def heartbeat(self) -> None:
        c = self.vehicle.commander
        self.broadcast(encode_heartbeat(c.base_mode, c.custom_mode, int(c.system_status),
                                        self.vehicle.personality.autopilot))
        self._next_heartbeat_us = self.vehicle.clock.t_us + 1_000_000

    def after_step(self) -> None:
        """What a plant period sends: HEARTBEAT (with the battery check and the mission tick)
        once a second, every stream due in simulated time on every link, the events."""
        v = self.vehicle
        now_us = v.clock.t_us
        if now_us >= self._next_heartbeat_us:
            self.heartbeat()
            v.battery_check()
            self.mission_tick()
        lossy = v.cond.lossy
        for link, st in zip(self.links, self.streams, strict=True):
            for mid in st.due(now_us):
                if not self.stream_ready(mid):
                    continue
                truth = TRUTH_ENCODERS.get(mid)
                if truth is not None:
                    link.send(truth(self.snapshots.truth()))
                elif lossy and v.cond.lose():
                    link.lose()
                else:
                    link.send(ENCODERS[mid](self.snapshots.telemetry()))
        self.flush_events()
        self.flush()

    def stream_ready(self, mid: int) -> bool:
        """Whether stream ``mid`` has something to say now (always; an autopilot whose
        estimator warms up withholds its position until then)."""
        return True

    def flush_events(self) -> None:
        """The commander's events as STATUSTEXT on every link (and, once a wall second, how
        many messages were dropped)."""
        ev = self.vehicle.commander.events
        now = time.monotonic()
        if now - self._last_report_wall >= 1.0:
            self._last_report_wall = now
            drops = self.drops()
            if drops != self._reported_drops:
                why = f": {self.last_reject}" if self.last_reject else ""
                ev.append(Event(Severity.WARNING, f"Dropped {drops - self._reported_drops} msgs "
                                f"({drops} total){why}"))
                self._reported_drops, self.last_reject = drops, ""
        if not ev:
            return
        for e in ev:
            self._statustext_id += 1
            for msg in encode_statustext(int(e.severity), e.text, self._statustext_id):
                self.broadcast(msg)
        ev.clear()

    def drops(self) -> int:
        """The link counters summed into the SIM_RX_* parameters; the total dropped."""
        cn = self.counters
        cn["SIM_RX_NOTMAV"] = sum(link.stats.not_mavlink for link in self.links)
        cn["SIM_RX_MAV1"] = sum(link.stats.mavlink1 for link in self.links)  # read, not dropped
        cn["SIM_RX_UNKNOWN"] = sum(link.stats.unknown_id for link in self.links)
        cn["SIM_RX_BADSIG"] = sum(link.stats.bad_signature for link in self.links)
        cn["SIM_RX_TRUNC"] = sum(link.stats.truncated for link in self.links)
        total = sum(v for k, v in cn.items() if k.startswith("SIM_RX_")
                    and k not in ("SIM_RX_DROPPED", "SIM_RX_MAV1", "SIM_RX_IGNORED"))
        cn["SIM_RX_DROPPED"] = total
        return total

    # ----------------------------------------------------------------------------- inbound
    def serve(self, link: Link, until: float | None = None) -> None:
        """Handle what ``link`` has read (until wall time ``until``, None: all of it)."""
        for m in link.poll(until):
            tgt = target_system_of(m)
            if tgt not in (None, 0, self.sysid):
                self.counters["SIM_RX_OTHERSYS"] += 1
                continue
            try:
                inbound = self.decode(m)
            except BadInputError as exc:
                self.counters["SIM_RX_REJECTED"] += 1
                self.last_reject = str(exc)[:34]
                continue
            except Exception:  # noqa: BLE001 - a field pymavlink decoded oddly; drop it
                self.counters["SIM_RX_REJECTED"] += 1
                continue
            if inbound is None:
                continue
            try:
                self.handle(link, m.get_srcSystem(), m.get_srcComponent(), inbound,
                            -1 if tgt is None else tgt)
            except Exception:  # noqa: BLE001 - a bug must not take the vehicle down
                self.counters["SIM_INT_ERRORS"] += 1
                traceback.print_exc(file=sys.stderr)

    def handle(self, link: Link, src_sys: int, src_comp: int, m: Inbound,
               target_system: int = -1) -> None:
        """One inbound message from ``src_sys``/``src_comp`` on ``link``."""
        if isinstance(m, SetpointIn):
            self._setpoint(link, m)
        elif isinstance(m, CommandIn):
            self._command_in(link, src_sys, src_comp, m)
        elif isinstance(m, SetModeIn):
            # PX4 handles SET_MODE as DO_SET_MODE and acknowledges it as one
            if target_system != self.sysid:
                return
            main, sub = (m.custom_mode >> 16) & 0xFF, (m.custom_mode >> 24) & 0xFF
            cmd = CommandIn(CMD_DO_SET_MODE, (float(m.base_mode), float(main), float(sub),
                                              0.0, 0.0, 0.0, 0.0), self.compid, False,
                            self.sysid)
            self.after_ack = []
            result = self.command(link, cmd)
            link.send(encode_command_ack(CMD_DO_SET_MODE, int(result), src_sys, src_comp))
            self.flush_events()
        elif isinstance(m, MissionIn):
            self.missions.handle(link, src_sys, src_comp, m)
        elif isinstance(m, FtpIn):
            if target_system == self.sysid:
                out = ftp.reply(m.payload)
                if out is not None:
                    link.send(encode_ftp(out, src_sys))
        elif isinstance(m, ParamListIn):
            self.param_list(link)
        elif isinstance(m, ParamReadIn):
            self.param_read(link, m)
        elif isinstance(m, ParamSetIn):
            if m.name != HASH_PARAM:  # (its PARAM_SET: "stop sending", the list is out whole)
                self.param_set(m)
        elif isinstance(m, TimesyncIn):
            if m.tc1 == 0:
                link.send(encode_timesync(self.vehicle.clock.t_us * 1000, m.ts1))
        elif isinstance(m, PingIn):
            link.send(encode_ping(m.time_usec, m.seq, m.source_system, m.source_component))

    def _setpoint(self, link: Link, m: SetpointIn) -> None:
        v = self.vehicle
        if not v.personality.accepts(m.setpoint):
            self.counters["SIM_RX_IGNORED"] += 1  # PX4 1.14+: no such input
            return
        sp = v.local_setpoint(m.setpoint, m.frame)
        line = v.cond.setpoints
        if line.instant:
            v.take_setpoint(sp)
        else:  # lost, or acted on in the step it arrives in (simulated time)
            line.send(v.clock.t_s, sp)
        self.setpoints_received += 1
        self.stepper = link
        if self.lockstep:
            for _ in range(self.lockstep_steps):
                self.advance()

    def _command_in(self, link: Link, src_sys: int, src_comp: int,
                    m: CommandIn) -> None:
        if not self.vehicle.personality.command_for_us(m.command, m.target_system,
                                                       m.target_component, self.sysid,
                                                       self.compid):
            return
        self.after_ack = []
        result = self.command(link, m)
        if self.vehicle.home_on_arming():
            self.snapshots.clear()  # this step's snapshot had the old home
        link.send(encode_command_ack(m.command, int(result), src_sys, src_comp))
        for reply in self.after_ack:
            link.send(reply)
        self.flush_events()

    def mission_tick(self) -> None:
        """Once a second: MISSION_CURRENT and the upload retries."""
        self.missions.tick()

    # ---------------------------------------------------------------------------- commands
    def command(self, link: Link, m: CommandIn) -> Result:
        """A COMMAND_LONG / COMMAND_INT's result (replies to go after the ACK in
        :attr:`after_ack`)."""
        pers = px4.handle_command(self.vehicle, m)
        if pers is not None:
            return pers  # type: ignore[no-any-return]
        p = m.params
        if m.command == CMD_SET_MESSAGE_INTERVAL:
            return self._set_interval(link, p[0], p[1])
        if m.command == CMD_GET_MESSAGE_INTERVAL:
            if not math.isfinite(p[0]):
                return Result.DENIED
            st = self.streams[self.links.index(link)]
            mid = int(p[0])
            iv = st.interval_us.get(mid)
            self.after_ack.append(encode_message_interval(mid, -1 if not iv else iv))
            return Result.ACCEPTED
        if m.command == CMD_REQUEST_MESSAGE:
            if not math.isfinite(p[0]):
                return Result.DENIED
            return self.request_message(link, int(p[0]))
        if m.command == CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            return self.request_message(link, MSG_ID_AUTOPILOT_VERSION)
        if m.command == CMD_REQUEST_PROTOCOL_VERSION:
            return self.request_message(link, MSG_ID_PROTOCOL_VERSION)
        if m.command == CMD_GET_HOME_POSITION:
            return self.request_message(link, STREAM_IDS["home_position"])
        return Result.UNSUPPORTED

    def _set_interval(self, link: Link, msg_id: float, interval: float) -> Result:
        if not (math.isfinite(msg_id) and math.isfinite(interval)):
            return Result.DENIED
        st = self.streams[self.links.index(link)]
        mid = int(msg_id)
        if mid not in st.default_us:
            return Result.DENIED
        iv = int(interval)
        if iv == 0:
            iv = st.default_us[mid]
        elif iv < 0:
            iv = 0
        st.set(mid, iv, self.vehicle.clock.t_us)
        return Result.ACCEPTED

    def request_message(self, link: Link, mid: int) -> Result:
        """REQUEST_MESSAGE: the message, after the ACK."""
        out = self.after_ack
        v = self.vehicle
        if mid == MSG_ID_AUTOPILOT_VERSION:
            ident = v.personality.identity
            out.append(encode_autopilot_version(self._uid, ident.capabilities,
                                                ident.flight_sw_version, ident.git_hash))
        elif mid == MSG_ID_PROTOCOL_VERSION:
            out.append(encode_protocol_version())
        elif mid == MSG_ID_COMPONENT_METADATA:
            out.append(encode_component_metadata((v.clock.t_us // 1000) & 0xFFFFFFFF))
        elif mid == MSG_ID_HEARTBEAT:
            c = v.commander
            out.append(encode_heartbeat(c.base_mode, c.custom_mode, int(c.system_status),
                                        v.personality.autopilot))
        elif mid == MSG_ID_MISSION_CURRENT:
            out.append(v.mission_current())
        elif mid in TRUTH_ENCODERS:
            out.append(TRUTH_ENCODERS[mid](self.snapshots.truth()))
        elif mid in ENCODERS:
            out.append(ENCODERS[mid](self.snapshots.telemetry()))
        else:
            return Result.DENIED
        return Result.ACCEPTED

    # ------------------------------------------------------------------------------ params
    def param_list(self, link: Link) -> None:
        """PARAM_REQUEST_LIST: the ``_HASH_CHECK`` value, then every parameter."""
        names = self.vehicle.params.names()
        self.drops()
        link.send(self._hash_value(len(names)))
        for i, name in enumerate(names):
            link.send(self.param_value(name, len(names), i))

    def param_read(self, link: Link, m: ParamReadIn) -> None:
        names = self.vehicle.params.names()
        self.drops()
        if m.index < 0 and m.name == HASH_PARAM:
            link.send(self._hash_value(len(names)))
            return
        name = names[m.index] if 0 <= m.index < len(names) else m.name
        if name in names:
            link.send(self.param_value(name, len(names), names.index(name)))

    def _hash_value(self, count: int) -> Message:
        """PARAM_VALUE ``_HASH_CHECK``: index -1 (65535 on the wire), UINT32 hash carried
        bytewise (PX4)."""
        wire = struct.unpack("<f", struct.pack("<I", self.vehicle.params.hash()))[0]
        return mav2.MAVLink_param_value_message(HASH_PARAM.encode(), wire,
                                                    mav2.MAV_PARAM_TYPE_UINT32, count, 65535)

    def param_value(self, name: str, count: int, index: int) -> Message:
        """PARAM_VALUE of ``name``."""
        table = self.vehicle.params
        value = table.get(name)
        return encode_param_value(name, value if value is not None else 0.0,
                                  table.is_int(name), count, index)

    def param_set(self, m: ParamSetIn) -> None:
        """PARAM_SET: what the new value changes; the value broadcast on every link."""
        v = self.vehicle
        table = v.params
        names = table.names()
        if m.name not in names:
            v.commander.events.append(Event(Severity.WARNING,
                                            f"Parameter {m.name[:16]} unknown"))
            self.flush_events()
            return
        why = table.set(m.name, m.value)
        if why is None:
            v.reconfigure(table.config)
            if m.name == "SIM_LS_STEPS":  # (--lockstep-steps holds until then)
                self.lockstep_steps = v.cfg.rates.lockstep_steps
            if m.name.startswith("SR_"):
                self.apply_stream_defaults()
            if m.name.startswith("SIM_LPOS") and not v.commander.armed:
                v.home_position = v.here()  # as after a reboot with that origin
                self.snapshots.clear()
        else:
            v.commander.events.append(Event(Severity.WARNING, why[-50:]))
        self.broadcast(self.param_value(m.name, len(names), names.index(m.name)))
        self.flush_events()
