"""The SITL flight controller: links + commander + flight control + plant + streams.

One :class:`Sitl` owns everything and runs in one thread. Per plant step (simulated time
``dt``): setpoints that have come through the link, commander update, inner loops (every
``SIM_CTRL_DEC`` steps, actuator setpoints every step) on the estimate, plant step, the
estimator's output of the new instant, then every stream due in simulated time on every link.
Inbound messages are handled between steps; in lockstep each accepted setpoint advances
``SIM_LS_STEPS`` steps. Conditions (:mod:`smc_sitl.conditions`) sit at the edges: estimate,
link (both directions), plant. What is PX4's (identity, modes, accepted setpoints, extra
parameters, command and mission semantics) is asked of the personality
(:mod:`smc_sitl.personalities.px4`); the mission store and protocol (:mod:`smc_sitl.mission`),
the navigator (:mod:`smc_sitl.navigator`) and FTP (:mod:`smc_sitl.ftp`) know no autopilot.
"""

from __future__ import annotations

import dataclasses
import math
import select
import struct
import sys
import time
import traceback
import zlib
from dataclasses import dataclass, field

from smc_offboard.conditions import IDEAL, Conditions
from smc_offboard.core import frames
from smc_offboard.core.params import VehicleParams
from smc_offboard.core.types import Command, VehicleState
from smc_offboard.model.dynamics import State, from_vehicle_state, to_vehicle_state
from smc_offboard.sim.disturbances import DisturbanceFn
from smc_sitl import ftp
from smc_sitl import mavlink_link as ml
from smc_sitl import setpoints as sps
from smc_sitl.autopilot import (
    AutoSub,
    Commander,
    Event,
    MainMode,
    Result,
    Severity,
)
from smc_sitl.clock import Pacer, SimClock
from smc_sitl.conditions import SitlConditions
from smc_sitl.config import ParamTable, SitlConfig
from smc_sitl.flight import FlightControl
from smc_sitl.land_detector import LandDetectorParams, LandInputs
from smc_sitl.mission import MissionProtocol, Reply
from smc_sitl.navigator import Navigator
from smc_sitl.personalities import px4
from smc_sitl.personalities.px4 import PX4, Geo, NavSpeeds
from smc_sitl.plant import Plant
from smc_sitl.setpoints import ActuatorSetpoint, PositionSetpoint, Setpoint
from smc_sitl.telemetry import (
    LANDED_IN_AIR,
    LANDED_LANDING,
    LANDED_ON_GROUND,
    LANDED_TAKEOFF,
    Telemetry,
    battery_state,
)

# MAV_CMD numbers handled here
CMD_NAV_RETURN_TO_LAUNCH = 20
CMD_NAV_LAND = 21
CMD_NAV_TAKEOFF = 22
CMD_DO_SET_MODE = 176
CMD_DO_CHANGE_SPEED = 178
CMD_DO_REPOSITION = 192
CMD_DO_SET_MISSION_CURRENT = 224
CMD_MISSION_START = 300
CMD_ARM_DISARM = 400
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
#: MAV_BATTERY_CHARGE_STATE
BATTERY_OK, BATTERY_LOW, BATTERY_CRITICAL, BATTERY_EMERGENCY = 1, 2, 3, 4
#: MISSION_STATE
MISSION_STATE_NONE, MISSION_STATE_NOT_STARTED, MISSION_STATE_ACTIVE = 1, 2, 3
MISSION_STATE_COMPLETE = 5
#: The parameter-set hash PX4 sends first (QGroundControl's cache check).
HASH_PARAM = "_HASH_CHECK"


@dataclass
class LinkSpec:
    """Where a link binds and whom it speaks to first; ``profile`` names its default stream
    rates in the config (``gcs`` or ``api``)."""

    name: str
    bind: tuple[str, int]
    remote: tuple[str, int]
    profile: str


@dataclass
class _Streams:
    """Per-link stream schedule in simulated microseconds (interval 0 = off)."""

    default_us: dict[int, int]
    interval_us: dict[int, int] = field(default_factory=dict)
    due_us: dict[int, int] = field(default_factory=dict)
    next_us: int = 0

    def __post_init__(self) -> None:
        for mid, iv in self.default_us.items():
            self.set(mid, iv, 0)

    def set(self, mid: int, interval_us: int, now_us: int) -> None:
        self.interval_us[mid] = interval_us
        if interval_us > 0:
            self.due_us[mid] = now_us
        else:
            self.due_us.pop(mid, None)
        self.next_us = min(self.due_us.values(), default=1 << 62)

    def due(self, now_us: int) -> list[int]:
        if now_us < self.next_us:
            return []
        out = []
        for mid, d in self.due_us.items():
            if now_us >= d:
                out.append(mid)
                iv = self.interval_us[mid]
                nd = d + iv
                self.due_us[mid] = nd if nd > now_us else now_us + iv
        self.next_us = min(self.due_us.values())
        return out


def _hz_to_us(hz: float) -> int:
    return int(round(1e6 / hz)) if hz > 0.0 else 0


class Sitl:
    """The whole flight controller; :meth:`run_realtime` or :meth:`run_lockstep`."""

    #: Parsed message -> inbound value (a personality's SITL may read its setpoints by its
    #: own rules, :func:`smc_sitl.mavlink_link.decode_ardupilot`).
    decode = staticmethod(ml.decode)

    def __init__(self, cfg: SitlConfig, vehicle: VehicleParams, plant_vehicle: VehicleParams,
                 disturbance: DisturbanceFn, links: list[LinkSpec], x0: State, *,
                 airborne: bool = False, signing_key: bytes | None = None,
                 lockstep: bool = False, lockstep_steps: int | None = None,
                 conditions: Conditions = IDEAL, conditions_source: str = "",
                 personality: PX4 | None = None) -> None:
        self.cfg = cfg
        self.personality = personality or PX4(cfg.autopilot.px4_release)
        self.lockstep = lockstep
        self.vehicle = vehicle
        self.clock = SimClock(cfg.rates.dt_us)
        self.cond = SitlConditions(conditions, plant_vehicle, cfg.rates.dt_us, conditions_source)
        self.plant = Plant(plant_vehicle, disturbance, cfg.rates.dt_s, x0, airborne=airborne,
                           world=self.cond.world)
        self.cond.sense(self.clock.t_us, self.plant.x)
        self.commander = Commander(cfg, armed=airborne, personality=self.personality)
        self.flight = FlightControl(cfg, vehicle)
        real = self.plant.vehicle
        #: MPC_THR_HOVER's default: the real vehicle's hover throttle (as PX4's hover-thrust
        #: estimator finds it).
        self.hover_default = round(real.mass_kg * real.gravity_m_s2 / real.max_thrust_n, 4)
        self.nav = Navigator()
        self._nav_mode: tuple[MainMode, AutoSub] | None = None
        self._nav_active = False
        self.mission = MissionProtocol(self.personality.validate_item, self._mission_changed)
        self._mission_state = MISSION_STATE_NONE
        self._speed_override: float | None = None
        self._battery_state = BATTERY_OK
        self._stepper: ml.Link | None = None
        self.lockstep_steps = lockstep_steps or cfg.rates.lockstep_steps
        sysid, compid = cfg.link.system_id, cfg.link.component_id
        self.sysid, self.compid = sysid, compid
        self.links: list[ml.Link] = []
        self.streams: list[_Streams] = []
        for i, spec in enumerate(links):
            self.links.append(ml.Link(spec.name, spec.bind, spec.remote, sysid, compid,
                                      signing_key, link_id=i))
            self.streams.append(_Streams(self._defaults(spec.profile)))
        self.profiles = [spec.profile for spec in links]
        self.counters = dict.fromkeys(COUNTERS, 0)
        pers = self.personality
        hidden = frozenset() if pers.takes_actuator_controls else frozenset({"COM_OBL_ACT"})
        self.params = ParamTable(cfg, vehicle, self.counters,
                                 pers.extra_params(self.hover_default), hidden)
        self._apply_extra_params()
        self.setpoint: Setpoint | None = None
        self.command = Command(0.0, (0.0, 0.0, 0.0))
        self.consumed_mah = 0.0
        self.stop = False
        self._next_heartbeat_us = 0
        self._telemetry: Telemetry | None = None
        self._truth: Telemetry | None = None
        self._reported_drops = 0
        self._last_report_wall = 0.0
        self._uid = zlib.crc32(repr(cfg.link).encode())
        self.home = Geo(cfg.home.lat_deg, cfg.home.lon_deg, cfg.home.alt_m)
        self.plant_error: str | None = None
        self._last_reject = ""
        self._after_ack: list[ml.Message] = []
        self.setpoints_received = 0
        self._statustext_id = 0
        #: PX4 1.14+: seconds disarmed on the ground (the EKF's z origin drifts meanwhile),
        #: and HOME_POSITION (lat, lon, alt AMSL, local x y z), set at boot and on arming.
        self._drift_s = 0.0
        self._armed_before = self.commander.armed
        self.home_position = self._here() if self.personality.health_checks else None

    def _defaults(self, profile: str) -> dict[int, int]:
        rates = getattr(self.cfg.streams, profile).as_dict()
        out = {ml.STREAM_IDS[k]: _hz_to_us(v) for k, v in rates.items()}
        out.update(dict.fromkeys(ml.TRUTH_ENCODERS, 0))  # ground truth: off until asked for
        return out

    # -------------------------------------------------------------------------------- run
    def close(self) -> None:
        for link in self.links:
            link.close()

    def _wait_io(self, timeout_s: float, spin_s: float = 0.0) -> None:
        """Serve what arrives within ``timeout_s``; in real time, not much beyond it. The first
        ``spin_s`` of the wait polls instead of sleeping (low latency, one busy core)."""
        try:
            ready = self._poll_links(min(spin_s, timeout_s))
            if not ready:
                ready, _, _ = select.select(self.links, [], [], max(timeout_s - spin_s, 0.0))
        except InterruptedError:
            return
        until = None if self.lockstep else time.perf_counter() + max(timeout_s, 0.0)
        for link in ready:
            self._serve(link, until)
        if ready:
            self.flush()

    def _poll_links(self, spin_s: float) -> list[ml.Link]:
        """Links with input, polled without sleeping for up to ``spin_s``."""
        end = time.perf_counter() + spin_s
        while True:
            ready, _, _ = select.select(self.links, [], [], 0.0)
            if ready or time.perf_counter() >= end:
                return ready

    def run_realtime(self, speed: float = 1.0, duration_s: float | None = None,
                     spin_us: float | None = None) -> Pacer:
        """Free-running at ``speed`` x real time until :attr:`stop` (or ``duration_s``).

        Armed or off the ground, each step starts on its deadline (the last ``spin_us``
        polled: precise, one busy core). Disarmed on the ground, nothing there needs a precise
        period: it sleeps, and runs the steps that are due in bursts every ``SIM_IDLE_PACE``
        (input is still served as it arrives; stream stamps stay in simulated time)."""
        spin = self.cfg.rates.rt_spin_us if spin_us is None else spin_us
        pacer = Pacer(self.cfg.rates.dt_s, speed, spin_s=spin * 1e-6)
        self._heartbeat()
        self.flush()
        pacer.start()
        end_us = None if duration_s is None else int(duration_s * 1e6)
        idle_pace = self.cfg.rates.idle_pace_s
        while not self.stop and (end_us is None or self.clock.t_us < end_us):
            if self.idle:
                pacer.spin_s = 0.0
                pacer.wait(self._wait_io, idle_pace)
            else:
                pacer.spin_s = spin * 1e-6
                pacer.wait(self._wait_io)
            self.step()
        return pacer

    @property
    def idle(self) -> bool:
        """Disarmed on the ground (not held in a test stand): nothing needs precise time."""
        return not self.commander.armed and self.plant.on_ground and not self.plant.pinned

    def _client_gone(self, now: float) -> bool:
        """The client that stepped the lockstep clock is gone: its socket is closed (the
        ICMP port unreachable of what we sent came back), or nothing at all (setpoints,
        HEARTBEATs) has come from it for ``SIM_LS_STALL_T`` wall seconds."""
        link = self._stepper
        if link is None:
            return False
        return link.peer_gone or now - link.last_rx_s >= self.cfg.rates.lockstep_stall_s

    def run_lockstep(self, duration_s: float | None = None) -> None:
        """Simulated time advances only with accepted setpoints; while none arrive, a heartbeat
        every ``idle_heartbeat_s`` of wall time lets clients find the vehicle.

        The clock never runs on by itself while the client that steps it is there, however
        slowly it steps (a loaded machine, a debugger): lockstep runs do not depend on wall
        time. A vehicle does not freeze in the air when its offboard computer dies, though:
        if it is armed, has had setpoints, and that client is gone (:meth:`_client_gone`), it
        runs in real time (so ``COM_OF_LOSS_T`` and the other failsafes act) until a setpoint
        comes again."""
        self._heartbeat()
        self.flush()
        idle = self.cfg.link.idle_heartbeat_s
        last_step, last_hb = self.clock.steps, time.monotonic()
        pacer: Pacer | None = None
        end_us = None if duration_s is None else int(duration_s * 1e6)
        while not self.stop and (end_us is None or self.clock.t_us < end_us):
            now = time.monotonic()
            if (self.commander.armed and self.setpoints_received and not self.plant.pinned
                    and self._client_gone(now)):
                if pacer is None:
                    pacer = Pacer(self.cfg.rates.dt_s, spin_s=self.cfg.rates.rt_spin_us * 1e-6)
                    self.commander.events.append(Event(
                        Severity.WARNING, "Lockstep: offboard client gone, real time"))
                n_sp = self.setpoints_received
                pacer.wait(self._wait_io)
                if self.setpoints_received == n_sp:
                    self.step()
                last_step, last_hb = self.clock.steps, time.monotonic()
                continue
            pacer = None
            self._wait_io(max(0.0, min(last_hb + idle - now, 0.2)),
                          self.cfg.rates.lockstep_spin_us * 1e-6)
            now = time.monotonic()
            if self.clock.steps != last_step:
                last_step, last_hb = self.clock.steps, now
            elif now - last_hb >= idle:
                self._heartbeat()
                self._mission_tick()
                self._flush_events()
                self.flush()
                last_hb = now

    # ------------------------------------------------------------------------------- step
    def step(self) -> None:
        """One plant period."""
        c, t = self.commander, self.clock.t_s
        line = self.cond.setpoints
        if not line.instant:
            arrived = line.receive(t)
            if arrived is not None:
                self.setpoint = arrived
                c.on_setpoint(t)
        landed = self.plant.on_ground
        dec = self.cfg.rates.inner_loop_decimation
        control = self.clock.steps % dec == 0
        if control:
            if c.land_detector is not None:
                self._detect_land(t, c.main)
            c.update(t, landed)
            if c.main == MainMode.OFFBOARD and (self.plant.pinned
                                                or self.plant.scenario_t_s is None):
                self.plant.release()
        sp = self.setpoint
        if isinstance(sp, ActuatorSetpoint) and c.main == MainMode.OFFBOARD and c.armed:
            self.command = self.flight.direct(sp)  # every step: straight to the mixer
        elif control:
            est = self._board(self.cond.estimate(t, self.plant.x))
            self._navigate(t, est, self.cfg.rates.dt_s * dec, landed)
            self.command = self.flight.update(c.mode, c.armed, est, sp,
                                              self.cfg.rates.dt_s * dec, landed)
            if self.flight.takeoff_done:
                c.takeoff_complete()
        cmd = self.command
        if self.personality.health_checks:  # PX4 1.14+ SIH's allocator (MC_AIRMODE 0)
            cmd = px4.allocate_airmode_off(cmd, self.vehicle)
        try:
            self.plant.step(cmd)
        except FloatingPointError as exc:  # keep serving; report once
            if self.plant_error is None:
                self.plant_error = str(exc)
                c.events.append(Event(Severity.EMERGENCY, "Simulation diverged; plant frozen"))
            self.plant.pinned = True
        self.clock.advance()
        if self.personality.health_checks:
            self._ekf_origin(self.plant.dt_s)
        now_us = self.clock.t_us
        self.cond.sense(now_us, self.plant.x)
        u = self.plant.input
        current = self.cfg.battery.drain_a_per_n * u.thrust_n
        self.consumed_mah += current * self.plant.dt_s / 3.6
        self._telemetry = self._truth = None
        if now_us >= self._next_heartbeat_us:
            self._heartbeat()
            self._battery_check()
            self._mission_tick()
        lossy = self.cond.lossy
        for link, st in zip(self.links, self.streams, strict=True):
            for mid in st.due(now_us):
                if not self.stream_ready(mid):
                    continue
                truth = ml.TRUTH_ENCODERS.get(mid)
                if truth is not None:
                    link.send(truth(self.truth()))
                elif lossy and self.cond.lose():
                    link.lose()
                else:
                    link.send(ml.ENCODERS[mid](self.telemetry()))
        self._flush_events()
        self.flush()

    def stream_ready(self, mid: int) -> bool:
        """Whether stream ``mid`` has something to say now (always; an autopilot whose
        estimator warms up withholds its position until then)."""
        return True

    def flush(self) -> None:
        """Send what every link has queued."""
        for link in self.links:
            link.flush()

    def _heartbeat(self) -> None:
        c = self.commander
        msg = ml.encode_heartbeat(c.base_mode, c.custom_mode, int(c.system_status),
                                  self.personality.autopilot)
        for link in self.links:
            link.send(msg)
        self._next_heartbeat_us = self.clock.t_us + 1_000_000

    # -------------------------------------------------------------------------- navigator
    def nav_speeds(self) -> NavSpeeds:
        """The navigator's speeds and heights, from the parameters (and DO_CHANGE_SPEED)."""
        g = self.params.get
        cm, pos = self.cfg.commander, self.cfg.position
        cruise = self._speed_override or float(g("MPC_XY_CRUISE") or 5.0)
        return NavSpeeds(min(cruise, pos.xy_vel_max_m_s), pos.z_vel_max_up_m_s,
                         pos.z_vel_max_dn_m_s, cm.takeoff_speed_m_s, cm.land_speed_m_s,
                         float(g("NAV_ACC_RAD") or 2.0), float(g("RTL_RETURN_ALT") or 0.0),
                         float(g("RTL_DESCEND_ALT") or 0.0), float(g("RTL_LAND_DELAY") or 0.0))

    def _enu_of(self, lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
        n, e, d = frames.geodetic_to_ned(lat_deg, lon_deg, alt_m, self.home.lat_deg,
                                         self.home.lon_deg, self.home.alt_m)
        return e, n, -d

    def start_legs(self, legs: list, est: VehicleState | None = None) -> None:
        """Fly ``legs`` from where the vehicle is (the navigator's modes)."""
        s = est or self.cond.estimate(self.clock.t_s, self.plant.x)
        self.nav.start(legs, s.pos_enu_m, s.euler_rad[2])
        self._nav_active = True
        self._nav_mode = self.commander.mode

    def _navigate(self, t: float, est: VehicleState, dt: float, landed: bool) -> None:
        """Start the legs of a mode on entering it; the navigator's setpoint for the loops."""
        c = self.commander
        mode = c.mode
        if mode != self._nav_mode:
            self._nav_mode = mode
            self._nav_active = False
            sp = self.nav_speeds()
            if mode == px4.RTL:
                self.start_legs(self.personality.rtl_legs_from(est.pos_enu_m[2], sp), est)
            elif mode == px4.MISSION_MODE:
                self.start_legs(self.personality.mission_legs(
                    self.mission.mission, self.mission.current, self.home, self._enu_of, sp,
                    landed), est)
                self._mission_state = MISSION_STATE_ACTIVE
            if mode != px4.MISSION_MODE and self._mission_state == MISSION_STATE_ACTIVE:
                self._mission_state = MISSION_STATE_NOT_STARTED
        if self._nav_active and mode in px4.NAV_MODES and c.armed:
            self.flight.nav_out = self.nav.update(t, dt, est.pos_enu_m, est.euler_rad[2], landed)
            self._nav_events()
        else:
            self.flight.nav_out = None

    def _nav_events(self) -> None:
        started, reached = self.nav.take_events()
        if not (started or reached) and not (self.nav.finished
                                             and self._mission_state == MISSION_STATE_ACTIVE):
            return
        in_mission = self.commander.mode == px4.MISSION_MODE
        if in_mission:
            for seq in reached:
                self._broadcast(ml.encode_mission_item_reached(seq))
            if started:
                self.mission.current = started[-1]
            if self.nav.finished and self._mission_state == MISSION_STATE_ACTIVE:
                self._mission_state = MISSION_STATE_COMPLETE
                self.commander.events.append(Event(Severity.INFO, "Mission finished, loitering"))
            self._send_mission_current()

    def _mission_changed(self, mission_type: int) -> None:
        self.commander.mission_available = bool(self.mission.mission)
        if mission_type == 0:
            self._mission_state = (MISSION_STATE_NOT_STARTED if self.mission.mission
                                   else MISSION_STATE_NONE)
            if self.commander.mode == px4.MISSION_MODE:
                self._nav_mode = None  # fly the new mission from its current item
        if mission_type == -1 and self.commander.mode == px4.MISSION_MODE:
            self._nav_mode = None

    def _send_mission_current(self) -> None:
        n = len(self.mission.mission)
        seq = self.mission.current if n else 0
        self._broadcast(ml.encode_mission_current(seq, n, self._mission_state))

    def _mission_tick(self) -> None:
        """MISSION_CURRENT once a second (PX4 streams it), retries of an upload."""
        self._send_mission_current()
        for r in self.mission.tick(time.monotonic()):
            self._mission_reply(r)

    def _broadcast(self, msg: ml.Message) -> None:
        for link in self.links:
            link.send(msg)

    def _battery_check(self) -> None:
        """BAT_LOW_THR / BAT_CRIT_THR / BAT_EMERGEN_THR: the charge state and the warnings."""
        frac = max(0.0, 1.0 - self.consumed_mah / self.cfg.battery.capacity_mah)
        g = self.params.get
        state = BATTERY_OK
        for thr, st in (("BAT_LOW_THR", BATTERY_LOW), ("BAT_CRIT_THR", BATTERY_CRITICAL),
                        ("BAT_EMERGEN_THR", BATTERY_EMERGENCY)):
            v = g(thr)
            if v is not None and frac <= float(v):
                state = st
        if state > self._battery_state:
            text = {BATTERY_LOW: "Low battery level! Return advised",
                    BATTERY_CRITICAL: "Critical battery level!",
                    BATTERY_EMERGENCY: "Emergency battery level!"}[state]
            self.commander.events.append(Event(Severity.CRITICAL if state > BATTERY_LOW
                                               else Severity.WARNING, text))
        self._battery_state = state

    def _apply_extra_params(self) -> None:
        """What the personality's parameters do: MPC_THR_HOVER scales the position loop,
        CAL_*_ID 0 is an uncalibrated sensor (arming refused, SYS_STATUS unhealthy), a
        CAL_MAGn_ID of a magnetometer that is not there refuses arming too, the offboard-loss
        action of 1.14+ is COM_OBL_RC_ACT."""
        g = self.params.get
        hover = g("MPC_THR_HOVER")
        yaw_w = g("MC_YAW_WEIGHT")
        self.flight.yaw_weight = None if yaw_w is None else float(yaw_w)
        self.flight.configure(self.cfg, None if hover is None or hover == self.hover_default
                              else float(hover))
        problems, unhealthy = [], 0
        for name, text, bit in (("CAL_ACC0_ID", "Accel Sensor 0 missing", 2),
                                ("CAL_GYRO0_ID", "Gyro Sensor 0 missing", 1),
                                ("CAL_MAG0_ID", "Compass Sensor 0 missing", 4)):
            if g(name) == 0:
                problems.append(text)
                unhealthy |= bit
        for i in (1, 2, 3):
            if g(f"CAL_MAG{i}_ID") not in (None, 0):
                problems.append(f"Compass Sensor {i} missing")
                unhealthy |= 4
        self.commander.sensor_problem = problems[0] if problems else ""
        self._sensors_unhealthy = unhealthy
        # SENS_BOARD_ROT and SENS_BOARD_X/Y/Z_OFF: PX4 turns the IMU data by the board rotation;
        # on this perfectly aligned simulated board that makes the estimate turned by it
        rot = px4.BOARD_ROTATIONS[int(g("SENS_BOARD_ROT") or 0)]
        offs = tuple(float(g(f"SENS_BOARD_{a}_OFF") or 0.0) for a in "XYZ")
        self._board_q: frames.Quat | None = None
        if any(rot) or any(offs):
            def q_frd(r: float, p: float, y: float) -> frames.Quat:  # FRD Euler -> FLU q
                return frames.quat_from_euler((math.radians(r), -math.radians(p),
                                               -math.radians(y)))
            self._board_q = frames.quat_mul(q_frd(*offs), q_frd(*rot))
        ld = self.commander.land_detector
        if ld is not None:
            ld.configure(LandDetectorParams(
                float(g("LNDMC_TRIG_TIME")), float(g("LNDMC_Z_VEL_MAX")),  # type: ignore[arg-type]
                float(g("LNDMC_XY_VEL_MAX")), float(g("LNDMC_ROT_MAX")),  # type: ignore[arg-type]
                float(g("MPC_THR_MIN")), float(g("MPC_MANTHR_MIN")),  # type: ignore[arg-type]
                float(hover if hover is not None else self.hover_default)))
        rc_act = g("COM_OBL_RC_ACT")
        self.commander.loss_action = None if rc_act is None else int(rc_act)

    def _tilt(self) -> float:
        """Angle between body z and world z (rad)."""
        x = self.plant.x
        return math.acos(max(-1.0, min(1.0, math.cos(x[9]) * math.cos(x[10]))))

    # ------------------------------------------------------------- PX4 1.14+: EKF, land
    @property
    def lpos_z_offset(self) -> float:
        """PX4 1.14+ SIH: the local z (NED) of the true ground, the EKF's origin being off it:
        ``SIM_LPOS_Z0`` plus ``SIM_LPOS_ZDRIFT`` per second disarmed on the ground (at most
        1 m either way); 0 on <= 1.13."""
        if not self.personality.health_checks:
            return 0.0
        g = self.params.get
        drift = float(g("SIM_LPOS_ZDRIFT") or 0.0) * self._drift_s  # type: ignore[arg-type]
        return float(g("SIM_LPOS_Z0") or 0.0) + max(-1.0, min(1.0, drift))  # type: ignore

    @property
    def ekf_origin_alt_m(self) -> float:
        """PX4 1.14+ SIH: the EKF's origin altitude (``ref_alt``) is ``SIM_LPOS_Z0`` above the
        ground too (fixed at its first z reset: the 1.15 ULogs have ref_alt 1.48 / 1.88 m
        above SIH's ground), so the AMSL estimate, origin minus local z, is off only by the
        drift (ULog: -0.66 .. -0.37 m before arming); 0 on <= 1.13."""
        if not self.personality.health_checks:
            return 0.0
        return float(self.params.get("SIM_LPOS_Z0") or 0.0)  # type: ignore[arg-type]

    def _ekf_origin(self, dt: float) -> None:
        if not self.commander.armed and self.plant.on_ground:
            self._drift_s += dt
        self._home_on_arming()

    def _here(self) -> tuple[float, float, float, float, float, float]:
        """The estimate's position as HOME_POSITION gives it (lat, lon, alt AMSL, local NED)."""
        s = self.cond.estimate(self.clock.t_s, self.plant.x)
        n, e, d = frames.enu_to_ned(s.pos_enu_m)
        d += self.lpos_z_offset
        h = self.home
        lat, lon, alt = frames.ned_to_geodetic((n, e, d), h.lat_deg, h.lon_deg,
                                               h.alt_m + self.ekf_origin_alt_m)
        return lat, lon, alt, n, e, d

    def _home_on_arming(self) -> None:
        """PX4 1.14+ ``Commander::arm``: home is set where the vehicle arms (COM_HOME_EN)."""
        armed = self.commander.armed
        if armed and not self._armed_before and self.personality.health_checks:
            self.home_position = self._here()
            self._telemetry = self._truth = None  # this step's snapshot had the old home
        self._armed_before = armed

    def _detect_land(self, t: float, main: MainMode) -> None:
        """Feed the land detector (PX4 1.14+) what PX4's reads: the collective thrust
        setpoint, the estimate's speeds and roll-pitch rate, the accelerometer, whether the
        climb rate is controlled (Position, Auto, Offboard position / velocity) and the
        trajectory's vertical speed."""
        c = self.commander
        s = self.cond.estimate(t, self.plant.x)
        vx, vy, vz = s.vel_enu_m_s
        p, q, _ = s.rates_flu_rad_s
        fx, fy, fz = self.plant.specific_force_flu
        climb = main in (MainMode.POSCTL, MainMode.AUTO) or (
            main == MainMode.OFFBOARD and isinstance(self.setpoint, PositionSetpoint))
        pt = self.flight.pos_target
        vz_sp = -pt.vel_enu_m_s[2] if pt is not None and climb else math.nan
        assert c.land_detector is not None
        c.land_detector.update(t, LandInputs(
            c.armed, self.command.thrust_n / self.flight.fs.thrust_n, -vz, math.hypot(vx, vy),
            math.hypot(p, q), math.sqrt(fx * fx + fy * fy + fz * fz), climb, vz_sp))

    def telemetry(self) -> Telemetry:
        """What this step's telemetry reports: the estimate sampled ``L`` ago (the truth of
        now without conditions), stamped with its sample time."""
        if self._telemetry is None:
            t_us, x = self.cond.sample(self.clock.t_us, self.plant.x)
            if self._board_q is not None:
                x = from_vehicle_state(self._board(to_vehicle_state(t_us * 1e-6, x)))
            self._telemetry = self._snapshot(t_us, x)
        return self._telemetry

    def _board(self, s: VehicleState) -> VehicleState:
        """The estimate as a board turned by ``q_b`` makes it: attitude q ⊗ q_b*, body rates
        R_b ω (positions and world velocities are not the IMU's)."""
        qb = self._board_q
        if qb is None:
            return s
        q = frames.quat_mul(frames.quat_from_euler(s.euler_rad), frames.quat_conj(qb))
        return VehicleState(s.t_s, s.pos_enu_m, s.vel_enu_m_s, frames.euler_from_quat(q),
                            frames.quat_rotate(qb, s.rates_flu_rad_s))

    def truth(self) -> Telemetry:
        """The true state of now (HIL_STATE_QUATERNION)."""
        if self._truth is None:
            self._truth = (self.telemetry() if self.cond.ideal_edges and not self.lpos_z_offset
                           else self._snapshot(self.clock.t_us, self.plant.x, truth=True))
        return self._truth

    def _snapshot(self, t_us: int, x: State, truth: bool = False) -> Telemetry:
        c, p = self.commander, self.plant
        ld = c.land_detector
        if (p.on_ground if ld is None else ld.landed):
            landed = LANDED_ON_GROUND
        elif c.mode == (MainMode.AUTO, AutoSub.TAKEOFF):
            landed = LANDED_TAKEOFF
        elif c.mode == (MainMode.AUTO, AutoSub.LAND):
            landed = LANDED_LANDING
        else:
            landed = LANDED_IN_AIR
        wmax = p.vehicle.omega_max_rad_s
        outs = tuple(math.sqrt(max(s, 0.0)) / wmax for s in p.omega_sq)
        b = self.cfg.battery
        h = self.cfg.home
        current = b.drain_a_per_n * p.input.thrust_n
        return Telemetry(
            t_us, x, p.specific_force_flu, outs,  # type: ignore[arg-type]
            self.flight.target, c.base_mode, c.custom_mode, int(c.system_status), landed,
            battery_state(b.voltage_v, b.capacity_mah, self.consumed_mah, current),
            (h.lat_deg, h.lon_deg, h.alt_m + (0.0 if truth else self.ekf_origin_alt_m)),
            self.counters["SIM_RX_DROPPED"],
            c.armed or not c.arm_check(self.clock.t_s, p.on_ground, self._tilt()),
            self.clock.t_us, frames.enu_to_ned(self.cond.world.wind.enu_m_s),
            pos_target=self.flight.pos_target if c.armed else None,
            sensors_unhealthy=self._sensors_unhealthy, battery_charge_state=self._battery_state,
            lpos_z_offset_m=0.0 if truth else self.lpos_z_offset,
            home_position=self.home_position)

    # ----------------------------------------------------------------------------- events
    def _flush_events(self) -> None:
        ev = self.commander.events
        now = time.monotonic()
        if now - self._last_report_wall >= 1.0:
            self._last_report_wall = now
            drops = self._drops()
            if drops != self._reported_drops:
                why = f": {self._last_reject}" if self._last_reject else ""
                ev.append(Event(Severity.WARNING, f"Dropped {drops - self._reported_drops} msgs "
                                f"({drops} total){why}"))
                self._reported_drops, self._last_reject = drops, ""
        if not ev:
            return
        for e in ev:
            self._statustext_id += 1
            for msg in ml.encode_statustext(int(e.severity), e.text, self._statustext_id):
                for link in self.links:
                    link.send(msg)
        ev.clear()

    def _drops(self) -> int:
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

    # ---------------------------------------------------------------------------- inbound
    def _serve(self, link: ml.Link, until: float | None = None) -> None:
        for m in link.poll(until):
            tgt = ml.target_system_of(m)
            if tgt not in (None, 0, self.sysid):
                self.counters["SIM_RX_OTHERSYS"] += 1
                continue
            try:
                inbound = self.decode(m)
            except ml.BadInputError as exc:
                self.counters["SIM_RX_REJECTED"] += 1
                self._last_reject = str(exc)[:34]
                continue
            except Exception:  # noqa: BLE001 - a field pymavlink decoded oddly; drop it
                self.counters["SIM_RX_REJECTED"] += 1
                continue
            if inbound is None:
                continue
            try:
                self._handle(link, m.get_srcSystem(), m.get_srcComponent(), inbound,
                             -1 if tgt is None else tgt)
            except Exception:  # noqa: BLE001 - a bug must not take the vehicle down
                self.counters["SIM_INT_ERRORS"] += 1
                traceback.print_exc(file=sys.stderr)

    def _take_setpoint(self, sp: Setpoint, frame: int) -> Setpoint:
        """A position setpoint in another frame made local, now (``setpoints.resolve_*``)."""
        if isinstance(sp, PositionSetpoint) and frame == sps.FRAME_LOCAL_NED and (
                self.lpos_z_offset):  # z in the EKF's local frame (PX4 1.14+: not the ground)
            x, y, z = sp.pos_enu_m
            return dataclasses.replace(sp, pos_enu_m=(x, y, z + self.lpos_z_offset))
        if not isinstance(sp, PositionSetpoint) or frame == sps.FRAME_LOCAL_NED:
            return sp
        if frame in sps.GLOBAL_FRAMES:
            h = self.home
            return sps.resolve_global(sp, frame, (h.lat_deg, h.lon_deg, h.alt_m))
        s = self.cond.estimate(self.clock.t_s, self.plant.x)
        return sps.resolve_local(sp, frame, s.pos_enu_m, s.euler_rad[2])

    def _handle(self, link: ml.Link, src_sys: int, src_comp: int, m: ml.Inbound,
                target_system: int = -1) -> None:
        if isinstance(m, ml.SetpointIn):
            if not self.personality.accepts(m.setpoint):
                self.counters["SIM_RX_IGNORED"] += 1  # PX4 1.14+: no such input
                return
            sp = self._take_setpoint(m.setpoint, m.frame)
            line = self.cond.setpoints
            if line.instant:
                self.setpoint = sp
                self.commander.setpoint = sp
                self.commander.on_setpoint(self.clock.t_s)
            else:  # lost, or acted on in the step it arrives in (simulated time)
                line.send(self.clock.t_s, sp)
            self.setpoints_received += 1
            self._stepper = link
            if self.lockstep:
                for _ in range(self.lockstep_steps):
                    self.step()
        elif isinstance(m, ml.CommandIn):
            if not self.personality.command_for_us(m.command, m.target_system,
                                                   m.target_component, self.sysid, self.compid):
                return
            self._after_ack = []
            result = self._command(link, m)
            self._home_on_arming()
            link.send(ml.encode_command_ack(m.command, int(result), src_sys, src_comp))
            for reply in self._after_ack:
                link.send(reply)
            self._flush_events()
        elif isinstance(m, ml.SetModeIn):
            # PX4 handles SET_MODE as DO_SET_MODE and acknowledges it as one
            if target_system != self.sysid:
                return
            main, sub = (m.custom_mode >> 16) & 0xFF, (m.custom_mode >> 24) & 0xFF
            cmd = ml.CommandIn(CMD_DO_SET_MODE, (float(m.base_mode), float(main), float(sub),
                                                 0.0, 0.0, 0.0, 0.0), self.compid, False,
                               self.sysid)
            self._after_ack = []
            result = self._command(link, cmd)
            link.send(ml.encode_command_ack(CMD_DO_SET_MODE, int(result), src_sys, src_comp))
            self._flush_events()
        elif isinstance(m, ml.MissionIn):
            self._mission_message(link, src_sys, src_comp, m)
        elif isinstance(m, ml.FtpIn):
            if target_system == self.sysid:
                out = ftp.reply(m.payload)
                if out is not None:
                    link.send(ml.encode_ftp(out, src_sys))
        elif isinstance(m, ml.ParamListIn):
            names = self.params.names()
            self._drops()
            link.send(self._hash_value(len(names)))
            for i, name in enumerate(names):
                link.send(self._param_value(name, len(names), i))
        elif isinstance(m, ml.ParamReadIn):
            names = self.params.names()
            self._drops()
            if m.index < 0 and m.name == HASH_PARAM:
                link.send(self._hash_value(len(names)))
                return
            name = names[m.index] if 0 <= m.index < len(names) else m.name
            if name in names:
                link.send(self._param_value(name, len(names), names.index(name)))
        elif isinstance(m, ml.ParamSetIn):
            if m.name == HASH_PARAM:
                return  # "stop sending": the list has gone out whole already
            self._param_set(link, m)
        elif isinstance(m, ml.TimesyncIn):
            if m.tc1 == 0:
                link.send(ml.encode_timesync(self.clock.t_us * 1000, m.ts1))
        elif isinstance(m, ml.PingIn):
            link.send(ml.encode_ping(m.time_usec, m.seq, m.source_system, m.source_component))

    # ---------------------------------------------------------------------------- mission
    def _mission_message(self, link: ml.Link, src_sys: int, src_comp: int,
                         m: ml.MissionIn) -> None:
        mp = self.mission
        now = time.monotonic()
        replies: list[Reply]
        if m.kind == "REQUEST_LIST":
            replies = mp.request_list(m.mission_type)
        elif m.kind in ("REQUEST_INT", "REQUEST"):
            replies = mp.request_item(m.mission_type, m.seq, m.kind == "REQUEST_INT")
        elif m.kind == "COUNT":
            replies = mp.count(m.mission_type, m.count, (src_sys, src_comp), now)
            self._mission_link = link
        elif m.kind == "ITEM":
            assert m.item is not None
            replies = mp.item(m.item, now)
        elif m.kind == "CLEAR_ALL":
            replies = mp.clear(m.mission_type)
        elif m.kind == "SET_CURRENT":
            replies = mp.set_current(m.seq)
        else:  # the client's ACK of a download: nothing to do
            replies = []
        for r in replies:
            self._mission_reply(r, link, (src_sys, src_comp))

    def _mission_reply(self, r: Reply, link: ml.Link | None = None,
                       to: tuple[int, int] | None = None) -> None:
        link = link or getattr(self, "_mission_link", None) or self.links[0]
        tsys, tcomp = to or self.mission.partner
        if r.kind == "CURRENT":
            self._send_mission_current()
            return
        link.send(ml.encode_mission(r, tsys, tcomp))

    def mission_set_current(self, seq: int) -> None:
        self.mission.set_current(seq)
        self._send_mission_current()

    def set_cruise_speed(self, speed: float | None) -> None:
        """DO_CHANGE_SPEED: the speed of the navigator's legs from now on (None: the
        default, MPC_XY_CRUISE)."""
        self._speed_override = speed
        self.nav.set_speed(self.nav_speeds().cruise)

    # --------------------------------------------------------------------------- commands
    def _command(self, link: ml.Link, m: ml.CommandIn) -> Result:
        pers = px4.handle_command(self, m)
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
            self._after_ack.append(ml.encode_message_interval(mid, -1 if not iv else iv))
            return Result.ACCEPTED
        if m.command == CMD_REQUEST_MESSAGE:
            if not math.isfinite(p[0]):
                return Result.DENIED
            return self._request_message(link, int(p[0]))
        if m.command == CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            return self._request_message(link, ml.MSG_ID_AUTOPILOT_VERSION)
        if m.command == CMD_REQUEST_PROTOCOL_VERSION:
            return self._request_message(link, ml.MSG_ID_PROTOCOL_VERSION)
        if m.command == CMD_GET_HOME_POSITION:
            return self._request_message(link, ml.STREAM_IDS["home_position"])
        return Result.UNSUPPORTED

    def _set_interval(self, link: ml.Link, msg_id: float, interval: float) -> Result:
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
        st.set(mid, iv, self.clock.t_us)
        return Result.ACCEPTED

    def _request_message(self, link: ml.Link, mid: int) -> Result:
        out = self._after_ack
        if mid == ml.MSG_ID_AUTOPILOT_VERSION:
            ident = self.personality.identity
            out.append(ml.encode_autopilot_version(self._uid, ident.capabilities,
                                                   ident.flight_sw_version))
        elif mid == ml.MSG_ID_PROTOCOL_VERSION:
            out.append(ml.encode_protocol_version())
        elif mid == ml.MSG_ID_COMPONENT_METADATA:
            out.append(ml.encode_component_metadata((self.clock.t_us // 1000) & 0xFFFFFFFF))
        elif mid == ml.MSG_ID_HEARTBEAT:
            c = self.commander
            out.append(ml.encode_heartbeat(c.base_mode, c.custom_mode, int(c.system_status),
                                           self.personality.autopilot))
        elif mid == ml.MSG_ID_MISSION_CURRENT:
            n = len(self.mission.mission)
            out.append(ml.encode_mission_current(self.mission.current if n else 0, n,
                                                 self._mission_state))
        elif mid in ml.TRUTH_ENCODERS:
            out.append(ml.TRUTH_ENCODERS[mid](self.truth()))
        elif mid in ml.ENCODERS:
            out.append(ml.ENCODERS[mid](self.telemetry()))
        else:
            return Result.DENIED
        return Result.ACCEPTED

    # ----------------------------------------------------------------------------- params
    def _apply_stream_defaults(self) -> None:
        """New default rates (a PARAM_SET): streams that changed take them now."""
        for st, profile in zip(self.streams, self.profiles, strict=True):
            new = self._defaults(profile)
            for mid, iv in new.items():
                if st.default_us[mid] != iv:
                    st.default_us[mid] = iv
                    st.set(mid, iv, self.clock.t_us)

    def _hash_value(self, count: int) -> ml.Message:
        """PARAM_VALUE ``_HASH_CHECK``: index -1 (65535 on the wire), UINT32 hash carried
        bytewise (PX4)."""
        wire = struct.unpack("<f", struct.pack("<I", self.params.hash()))[0]
        return ml.mav2.MAVLink_param_value_message(HASH_PARAM.encode(), wire,
                                                    ml.mav2.MAV_PARAM_TYPE_UINT32, count, 65535)

    def _param_value(self, name: str, count: int, index: int) -> ml.Message:
        value = self.params.get(name)
        return ml.encode_param_value(name, value if value is not None else 0.0,
                                     self.params.is_int(name), count, index)

    def _param_set(self, link: ml.Link, m: ml.ParamSetIn) -> None:
        names = self.params.names()
        if m.name not in names:
            self.commander.events.append(Event(Severity.WARNING,
                                                f"Parameter {m.name[:16]} unknown"))
            self._flush_events()
            return
        why = self.params.set(m.name, m.value)
        if why is None:
            self.cfg = self.params.config
            self.commander.cfg = self.cfg
            self.flight.configure(self.cfg)
            self._apply_extra_params()
            if m.name == "SIM_LS_STEPS":  # (--lockstep-steps holds until then)
                self.lockstep_steps = self.cfg.rates.lockstep_steps
            if m.name.startswith("SR_"):
                self._apply_stream_defaults()
            if m.name.startswith("SIM_LPOS") and not self.commander.armed:
                self.home_position = self._here()  # as after a reboot with that origin
                self._telemetry = self._truth = None
        else:
            self.commander.events.append(Event(Severity.WARNING, why[-50:]))
        msg = self._param_value(m.name, len(names), names.index(m.name))
        for lk in self.links:  # PX4 broadcasts the new value on every link
            lk.send(msg)
        self._flush_events()


