"""The MAVLink session of an offboard flight: the autopilot's HEARTBEAT, its version and the
output path chosen from them, the telemetry streams asked for, the receive spin and the
dispatch of every message to what it updates, and the wait for the position estimate.

The output path: ``FlightConfig.output``, or when it is None the lowest-level one the autopilot
accepts, chosen from its HEARTBEAT and AUTOPILOT_VERSION (:mod:`smc_offboard.offboard.autopilot`)
before any setpoint leaves.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import partial
from typing import Any

from smc_offboard.core.types import VehicleState
from smc_offboard.offboard import ardupilot_actions, px4_actions
from smc_offboard.offboard.autopilot import FirmwareVersion, actuator_refusal, choose_output
from smc_offboard.offboard.commands import CommandQueue
from smc_offboard.offboard.config import EXIT_LINK, EXIT_USAGE, FlightAborted, FlightConfig
from smc_offboard.offboard.flight_record import FlightRecord
from smc_offboard.offboard.parameters import ParamClient
from smc_offboard.offboard.port import MavlinkPort
from smc_offboard.offboard.telemetry import TelemetryTracker, TruthTracker
from smc_offboard.offboard.timesync import TimesyncProbe
from smc_offboard.wire import flight_modes as fm
from smc_offboard.wire import link

#: In lockstep the simulator's clock stands still while it waits for a setpoint, so a peer
#: starved of CPU costs wall time, not safety: telemetry counts as lost only after this long
#: (or ``--telemetry-timeout`` if longer), i.e. when the simulator is really gone.
LOCKSTEP_TELEMETRY_TIMEOUT_S = 10.0

#: In lockstep, poll this long for the simulator's answer before sleeping: it comes within a
#: fraction of a millisecond, and a wake-up from sleep costs about as much on a small VM. (Not
#: 0: without it the same figures, but the first control step answers another instant of the
#: simulator's start, so the tlog's first messages come in another order.)
LOCKSTEP_SPIN_S = 0.002
#: In lockstep, wait for the simulator at most this long between two turns of the spin.
LOCKSTEP_WAIT_S = 0.002
#: In real time the spin sleeps until data arrives or its next timed duty is due (the caller's
#: step deadline, the heartbeat), at most this long: the duties timed elsewhere (TIMESYNC's
#: requests, the status line, the link's staleness) are due seconds apart, so this costs them
#: at most 10 ms and the loop about 100 wake-ups a second on top of the telemetry's.
REALTIME_MAX_WAIT_S = 0.01
#: ... and while a command waits to be sent or answered (its retries), or when the duty is
#: overdue (the caller did not act on it), 0.5 ms: never a busy loop.
POLL_WAIT_S = 0.0005
#: ATTITUDE_QUATERNION is taken only when no ATTITUDE came for this long (autopilot time): the
#: two at different rates and phases would make the control steps irregular.
ATTITUDE_PREFERRED_S = 0.5

#: Say that the position estimate is awaited once it has not come for this long.
ESTIMATE_NOTE_S = 2.0

#: The messages whose fields :meth:`Session.on_message` reads: decoded on arrival in the
#: spin (the telemetry from its struct, :data:`~smc_offboard.wire.framing.FIELDS_DECODED`); the
#: rest only when read (:class:`~smc_offboard.wire.framing.Frame`): those counted and logged
#: only, and HIL_STATE_QUATERNION, the metrics' truth, read after the step.
DISPATCHED = link.message_ids(
    ("ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "AUTOPILOT_VERSION",
     "HOME_POSITION", "GPS_GLOBAL_ORIGIN", "PARAM_VALUE", "STATUSTEXT", "TIMESYNC",
     "ATTITUDE_TARGET", "HEARTBEAT", "COMMAND_ACK"))
#: The telemetry a control step is made of (:meth:`Session._on_telemetry`).
_TELEMETRY = frozenset(("ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED"))


class Session:
    """The link to one autopilot and what it said: target, autopilot kind and version, armed
    state and mode, home, telemetry (``tracker``) and a simulator's truth (``truth``)."""

    def __init__(self, cfg: FlightConfig, port: MavlinkPort, clock: Callable[[], float],
                 record: FlightRecord) -> None:
        self.cfg = cfg
        self.port = port
        self.clock = clock
        self.record = record
        self.commands = CommandQueue(port.send, clock)
        self.tracker = TelemetryTracker(max(cfg.telemetry_timeout_s, LOCKSTEP_TELEMETRY_TIMEOUT_S)
                                        if cfg.lockstep else cfg.telemetry_timeout_s)
        self.truth = TruthTracker()
        #: The round trip, measured by the pre-flight checks.
        self.timesync = TimesyncProbe(port, clock)
        #: The parameter client, once the calibration reads parameters.
        self.params: ParamClient | None = None
        #: The output path (None until chosen, when cfg.output is None) and why.
        self.output: str | None = cfg.output
        self.output_reason = "--output" if cfg.output is not None else ""
        if cfg.controller == "px4_cascade" and cfg.output == "position":
            self.output_reason = "--controller px4_cascade: the autopilot's cascade flies it"
        self.autopilot_version: FirmwareVersion | None = None
        self.target: tuple[int, int] | None = None
        self.autopilot = fm.MAV_AUTOPILOT_PX4
        self.armed = False
        self.armed_at_start = False  # already flying: the take-off point is home
        self.custom_mode = 0
        #: A HEARTBEAT said OFFBOARD / GUIDED; a later one said another mode (an ACK of our
        #: own request does not count: a HEARTBEAT sent before it may still follow it)
        self.companion_mode_seen = False
        self.left_companion_mode = False
        #: the custom mode of the autopilot's last HEARTBEAT (not set by an ACK)
        self.heartbeat_mode: int | None = None
        #: the autopilot's last ATTITUDE_TARGET (what its own controller commands)
        self.attitude_target: Any = None
        self.home: link.Home | None = None
        self.origin_seen = False
        self.last_statustext = ""
        self._next_heartbeat = -math.inf  # wall clock
        self._estimate_noted = False
        self._estimate_since: float | None = None
        self._first_attitude_t: float | None = None
        self._next_origin_request = -math.inf
        #: the autopilot time of the newest ATTITUDE (ATTITUDE_QUATERNION is used without one)
        self._attitude_boot_s = -math.inf

    # ------------------------------------------------------------------ connection
    def wait_heartbeat(self) -> None:
        """The autopilot's first HEARTBEAT (not a GCS's or a companion's): its address."""
        deadline = self.clock() + self.cfg.heartbeat_timeout_s
        while self.clock() < deadline:
            self.heartbeat_out()
            found = [m for m in self.port.receive(0.1) if m.get_type() == "HEARTBEAT"
                     and m.autopilot != 8 and m.type not in (6, 18)]  # not a GCS, companion
            if not found:
                continue
            msg = found[0]
            self.target = (msg.get_srcSystem(), msg.get_srcComponent())
            self.autopilot = msg.autopilot
            self.commands.target = self.target
            self.on_message(msg)
            self.armed_at_start = self.armed
            return
        raise FlightAborted(f"no autopilot heartbeat on {self.port.address} within "
                            f"{self.cfg.heartbeat_timeout_s:g} s", EXIT_LINK)

    def choose_output(self) -> None:
        """Ask a PX4 for its version; take the output the autopilot accepts (when --output was
        not given) and say why; refuse an --output actuator it cannot take (exit 2)."""
        if self.autopilot == fm.MAV_AUTOPILOT_PX4 and self.output != "position":
            self._query_version()
        if self.output is None:
            choice = choose_output(self.autopilot, self.autopilot_version,
                                   self.cfg.version_timeout_s)
            self.output, self.output_reason = choice.mode, choice.reason
            if self.record.notify is not None:
                self.record.notify(f"output {choice.mode}: {choice.reason}")
        elif self.output == "actuator":
            refusal = actuator_refusal(self.autopilot, self.autopilot_version)
            if refusal is not None:
                raise FlightAborted(refusal, EXIT_USAGE)

    def _query_version(self) -> None:
        """AUTOPILOT_VERSION by MAV_CMD_REQUEST_MESSAGE; if that is refused, or nothing came
        within half the wait, by link.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES; at most
        ``version_timeout_s`` in all. Optional: a refusal or silence is no error."""
        request = link.MAV_CMD_REQUEST_MESSAGE
        t0 = self.clock()
        deadline, fallback_at = t0 + self.cfg.version_timeout_s, t0 + 0.5 * (
            self.cfg.version_timeout_s)
        self.commands.submit(request, (float(link.MESSAGE_IDS["AUTOPILOT_VERSION"]),),
                             optional=True)
        fell_back = False
        while self.autopilot_version is None and self.clock() < deadline:
            self.heartbeat_out()
            for msg in self.port.receive(0.01):
                self.on_message(msg)
            self.commands.poll()
            refused = self.commands.result_of(request) not in (None, link.MAV_RESULT_ACCEPTED,
                                                               link.MAV_RESULT_IN_PROGRESS)
            if not fell_back and (refused or self.clock() >= fallback_at):
                self.commands.cancel(request)
                self.commands.submit(link.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, (1.0,),
                                     optional=True)
                fell_back = True
        self.commands.cancel(request)
        self.commands.cancel(link.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES)

    def request_streams(self) -> None:
        """The telemetry at the control rate, home, and the landed state."""
        interval_us = 1e6 / self.cfg.rate_hz
        # ATTITUDE_QUATERNION: used if sent; HIL_STATE_QUATERNION: a simulator's ground truth,
        # for the metrics (with HOME_POSITION, the origin of its lat / lon)
        for name in ("ATTITUDE", "LOCAL_POSITION_NED", "HIL_STATE_QUATERNION"):
            self.commands.submit(link.MAV_CMD_SET_MESSAGE_INTERVAL,
                                 (link.MESSAGE_IDS[name], interval_us), optional=True)
        self.commands.submit(link.MAV_CMD_REQUEST_MESSAGE, (link.MESSAGE_IDS["HOME_POSITION"],),
                             optional=True)
        self.commands.submit(link.MAV_CMD_SET_MESSAGE_INTERVAL,
                             (link.MESSAGE_IDS["EXTENDED_SYS_STATE"], 2e5), optional=True)
        if self.cfg.identify:  # for smc-log identify: the rate loop's torques (PX4), or the
            for name in ("ACTUATOR_CONTROL_TARGET", "SERVO_OUTPUT_RAW"):  # motors (ArduPilot)
                self.commands.submit(link.MAV_CMD_SET_MESSAGE_INTERVAL,
                                     (link.MESSAGE_IDS[name], interval_us), optional=True)

    def exchange(self, until: Callable[[], bool], budget_s: float) -> None:
        """Serve the link (heartbeat, messages, parameter retries) until ``until()`` or
        ``budget_s`` has passed."""
        assert self.params is not None
        deadline = self.clock() + budget_s
        while not until() and self.clock() < deadline:
            self.heartbeat_out()
            for msg in self.port.receive(0.01):
                self.on_message(msg)
            self.params.poll()
            self.commands.poll()

    # ------------------------------------------------------------------ spin
    def heartbeat_out(self) -> None:
        now = self.clock()
        if now >= self._next_heartbeat:
            self.port.send(link.heartbeat_onboard())
            self._next_heartbeat = now + 1.0

    def serve(self, wake_at: float = math.inf) -> float:
        """One turn of the spin's receiving half: our heartbeat, all that has arrived (then one
        decision, the caller's), the commands' retries; the time of the decision. ``wake_at``
        (wall clock): the caller's next timed duty; in real time the wait for data ends then
        at the latest (:data:`REALTIME_MAX_WAIT_S`)."""
        self.heartbeat_out()
        if self.cfg.lockstep:
            wait, spin = LOCKSTEP_WAIT_S, LOCKSTEP_SPIN_S
        elif self.commands.busy():
            wait, spin = POLL_WAIT_S, 0.0
        else:
            due = min(wake_at, self._next_heartbeat) - self.clock()
            wait, spin = (min(due, REALTIME_MAX_WAIT_S) if due > 0.0 else POLL_WAIT_S), 0.0
        self.tracker.not_newer = False
        for msg in self.port.receive(wait, spin, DISPATCHED):
            self.on_message(msg)
        now = self.clock()
        self.commands.poll()
        self.timesync.poll(now)
        return now

    def check_link(self, now: float) -> None:
        """Telemetry that stopped ends the flight; before the estimate, wait for it."""
        if self.tracker.has_state():
            reason = self.tracker.stale(now)
            if reason is not None:
                raise FlightAborted(f"telemetry lost: {reason}", EXIT_LINK)
        if not self.estimate_ready():
            self._wait_for_estimate(now)

    def estimate_ready(self) -> bool:
        """The autopilot has a position estimate: LOCAL_POSITION_NED (which PX4 and ArduPilot
        send only once their estimator has an origin), on ArduPilot also its EKF origin or
        home (GPS_GLOBAL_ORIGIN / HOME_POSITION; arming is refused before)."""
        if not self.tracker.has_state():
            return False
        if self.autopilot == fm.MAV_AUTOPILOT_ARDUPILOTMEGA:
            return self.origin_seen or self.home is not None
        return True

    def _wait_for_estimate(self, now: float) -> None:
        """Before the estimate: say so once, ask again for the origin and home every 2 s, give
        up after ``ekf_timeout_s`` (after ``heartbeat_timeout_s + 5`` when not even ATTITUDE
        comes, i.e. no telemetry at all)."""
        waited = now - self.commands.created
        if self.cfg.lockstep and self.tracker.has_attitude():  # the simulator's time counts
            if self._first_attitude_t is None:
                self._first_attitude_t = self.tracker.attitude_time()
            waited = self.tracker.attitude_time() - self._first_attitude_t
        if not self.tracker.has_attitude() and self.autopilot != fm.MAV_AUTOPILOT_ARDUPILOTMEGA:
            if waited > self.cfg.heartbeat_timeout_s + 5.0:
                raise FlightAborted("no ATTITUDE and LOCAL_POSITION_NED telemetry", EXIT_LINK)
            return
        if self._estimate_since is None:
            self._estimate_since = now
        quick = self.autopilot != fm.MAV_AUTOPILOT_ARDUPILOTMEGA  # ArduPilot's takes 20-40 s
        if not self._estimate_noted and (not quick or now - self._estimate_since
                                         > ESTIMATE_NOTE_S):
            self._estimate_noted = True
            self.record.say(f"waiting for the autopilot's position estimate (EKF origin and "
                            f"home, LOCAL_POSITION_NED) up to {self.cfg.ekf_timeout_s:g} s")
        if waited > self.cfg.ekf_timeout_s:
            missing = ("LOCAL_POSITION_NED" if not self.tracker.has_state()
                       else "its EKF origin or home (GPS_GLOBAL_ORIGIN / HOME_POSITION)")
            raise FlightAborted(f"no position estimate within {self.cfg.ekf_timeout_s:g} s: "
                                f"the autopilot sent no {missing} (--ekf-timeout)", EXIT_LINK)
        if now >= self._next_origin_request and not self.commands.busy():
            self._next_origin_request = now + 2.0
            for name in ("GPS_GLOBAL_ORIGIN", "HOME_POSITION"):
                self.commands.submit(link.MAV_CMD_REQUEST_MESSAGE, (link.MESSAGE_IDS[name],),
                                     optional=True)

    # ------------------------------------------------------------------ dispatch
    def on_message(self, msg: Any) -> None:
        """Count a message of the autopilot's and update what it says."""
        mtype, stats = msg.get_type(), self.tracker.stats
        if mtype == "BAD_DATA":
            stats.count("BAD_DATA")
            return
        if self.target is None or (msg.get_srcSystem(), msg.get_srcComponent()) != self.target:
            return
        stats.count(mtype)
        stats.sequence(msg.get_seq())
        if mtype in _TELEMETRY:
            self._on_telemetry(mtype, msg)
        elif mtype == "HIL_STATE_QUATERNION":
            if self.home is not None:  # decoded after the step: the metrics' truth only
                self.truth.defer(partial(_true_state, msg, self.home))
        elif mtype == "AUTOPILOT_VERSION":
            self.autopilot_version = (FirmwareVersion.decode(msg.flight_sw_version)
                                      or self.autopilot_version)
        elif mtype == "HOME_POSITION":
            self.home = link.home_position(msg) or self.home
        elif mtype == "GPS_GLOBAL_ORIGIN":
            self.origin_seen = True
        elif mtype == "PARAM_VALUE":
            if self.params is not None:
                self.params.on_param_value(msg)
        elif mtype == "STATUSTEXT":
            self.last_statustext = link.statustext_str(msg)
        elif mtype == "TIMESYNC":
            self.timesync.on_message(msg)
        elif mtype == "ATTITUDE_TARGET":
            self.attitude_target = msg
        elif mtype == "HEARTBEAT":
            self.armed = bool(msg.base_mode & fm.MAV_MODE_FLAG_SAFETY_ARMED)
            self.custom_mode = self.heartbeat_mode = msg.custom_mode
            in_mode = fm.is_offboard(self.autopilot, msg.custom_mode)
            self.left_companion_mode |= self.companion_mode_seen and not in_mode
            self.companion_mode_seen |= in_mode
        elif mtype == "COMMAND_ACK":
            accepted = self.commands.on_ack(msg.command, msg.result)
            if accepted is not None:  # take effect now; the next HEARTBEAT confirms
                self._accepted(msg.command, accepted)

    def _on_telemetry(self, mtype: str, msg: Any) -> None:
        boot_s = msg.time_boot_ms * 1e-3
        if mtype == "ATTITUDE":
            self._attitude_boot_s = max(self._attitude_boot_s, boot_s)
        elif (mtype == "ATTITUDE_QUATERNION"
              and boot_s - self._attitude_boot_s < ATTITUDE_PREFERRED_S):
            return  # counted, not used: ATTITUDE comes
        now = self.clock()
        if mtype == "LOCAL_POSITION_NED":
            dec = link.local_position_enu(msg)
        else:
            dec = (link.attitude_enu(msg) if mtype == "ATTITUDE"
                   else link.attitude_quaternion_enu(msg))
        if dec is None:
            self.tracker.stats.rejected += 1
        elif mtype == "LOCAL_POSITION_NED":
            self.tracker.position(boot_s, dec[0], dec[1], now)
        else:
            self.tracker.attitude(boot_s, dec[0], dec[1], now)

    def _accepted(self, command: int, p: tuple[float, ...]) -> None:
        if command == link.MAV_CMD_COMPONENT_ARM_DISARM:
            self.armed = p[0] == 1.0
        elif command == link.MAV_CMD_DO_SET_MODE:
            if self.autopilot == fm.MAV_AUTOPILOT_ARDUPILOTMEGA:
                self.custom_mode = ardupilot_actions.custom_mode_set(p)
            else:
                self.custom_mode = px4_actions.custom_mode_set(p)


def _true_state(msg: Any, home: link.Home) -> VehicleState | None:
    """A HIL_STATE_QUATERNION as the simulator's true state about ``home`` (None: not finite)."""
    truth = link.hil_state_enu(msg, home)
    return None if truth is None else VehicleState(*truth)


__all__ = ["ESTIMATE_NOTE_S", "LOCKSTEP_SPIN_S", "LOCKSTEP_TELEMETRY_TIMEOUT_S", "Session"]
