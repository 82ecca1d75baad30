"""Scripted autopilots for the offboard tests: real pymavlink messages as PX4 1.15 and
ArduCopter send them, with the behaviour the offboard must cope with (no dynamics: the vehicle
stays where it is).

* ArduCopter: HEARTBEAT autopilot 3, ATTITUDE from the start; LOCAL_POSITION_NED,
  GPS_GLOBAL_ORIGIN and HOME_POSITION only once its EKF has an origin (``origin_after_s``);
  arming refused ("PreArm: Need Position Estimate", MAV_RESULT_FAILED) until ``arm_after_s``;
  GUIDED (4) refused without a position estimate; parameters by name, PARAM_SET echoed.
* PX4 1.15: HEARTBEAT autopilot 12, AUTOPILOT_VERSION 1.15.0; the local origin is not the
  ground (``ground_ned``, SIH's 1-2 m); a disarmed vehicle takes any mode; arming refused in
  POSCTL (no RC) and in OFFBOARD without a setpoint in the last 0.5 s ("Arming denied: Resolve
  system health failures first"); parameters with PX4's bytewise integers.
Both go silent ``silent_after_s`` after arming (the flight then ends on lost telemetry) but keep
answering PARAM_SET (so that a restore can be seen).
"""

from __future__ import annotations

import os
import threading
import time

os.environ.setdefault("MAVLINK20", "1")
from offboard_helpers import INT32, REAL32, serve_params  # noqa: E402
from pymavlink import mavutil  # noqa: E402

ARM, SET_MODE, REQUEST_MESSAGE = 400, 176, 512
ACCEPTED, DENIED, FAILED = 0, 2, 4
PX4_OFFBOARD, PX4_POSCTL = 6 << 16, 3 << 16
GUIDED = 4


class FakeAutopilot(threading.Thread):
    def __init__(self, port: int, kind: str, params: dict[str, tuple[float, int]],
                 ground_ned: tuple[float, float, float] = (0.0, 0.0, 0.0),
                 yaw_ned: float = 0.0, origin_after_s: float = 0.0, arm_after_s: float = 0.0,
                 silent_after_s: float = 1.5) -> None:
        super().__init__(daemon=True)
        self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1,
                                               source_component=1)
        self.kind = kind
        self.params = dict(params)
        self.ground_ned, self.yaw_ned = ground_ned, yaw_ned
        self.origin_after_s, self.arm_after_s = origin_after_s, arm_after_s
        self.silent_after_s = silent_after_s
        self.armed_at: float | None = None
        self.mode = PX4_POSCTL if kind == "px4" else 0  # ArduCopter STABILIZE
        self.events: list[tuple[float, str, object]] = []  # (time, what, detail)
        self.param_sets: list[tuple[str, float]] = []
        self.setpoints: list = []
        self.last_setpoint = -1.0
        self.stop = False
        self.t0 = time.monotonic()

    @property
    def autopilot(self) -> int:
        return 12 if self.kind == "px4" else 3

    def run(self) -> None:
        mav = self.conn.mav
        next_hb = 0.0
        while not self.stop and time.monotonic() - self.t0 < 30:
            now = time.monotonic() - self.t0
            silent = self.armed_at is not None and now - self.armed_at > self.silent_after_s
            if not silent:
                if now >= next_hb:
                    armed = 128 if self.armed_at is not None else 0
                    mav.heartbeat_send(2, self.autopilot, 1 | armed, self.mode, 4)
                    next_hb = now + 0.1
                ms = int(now * 1000)
                mav.attitude_send(ms, 0.0, 0.0, self.yaw_ned, 0.0, 0.0, 0.0)
                if now >= self.origin_after_s:
                    mav.local_position_ned_send(ms, *self.ground_ned, 0.0, 0.0, 0.0)
                    if self.kind == "ardupilot":
                        mav.gps_global_origin_send(-353632610, 1491652300, 584000)
            end = time.monotonic() + 0.02
            while (m := self.conn.recv_match(blocking=True,
                                             timeout=max(0.0, end - time.monotonic()))):
                self._handle(m, now, silent)

    def _handle(self, m, now: float, silent: bool) -> None:
        mav = self.conn.mav
        if serve_params(mav, m, self.params, self.kind == "px4", self.param_sets):
            if m.get_type() == "PARAM_SET":
                self.events.append((now, "PARAM_SET", self.param_sets[-1]))
            return
        if silent:
            return
        kind = m.get_type()
        if kind.startswith("SET_"):
            self.setpoints.append(m)
            self.last_setpoint = now
        elif kind == "COMMAND_LONG":
            self.events.append((now, "COMMAND", (m.command, m.param1, m.param2)))
            result = self._command(m, now)
            mav.command_ack_send(m.command, result)

    def _command(self, m, now: float) -> int:
        mav = self.conn.mav
        if m.command == REQUEST_MESSAGE and int(m.param1) == 148 and self.kind == "px4":
            mav.command_ack_send(m.command, ACCEPTED)
            mav.autopilot_version_send(0, (1 << 24) | (15 << 16) | 255, 0, 0, 0, [0] * 8,
                                       [0] * 8, [0] * 8, 0, 0, 0)
            return ACCEPTED
        if m.command == SET_MODE:
            mode = int(m.param2) << 16 | int(m.param3) << 24 if self.kind == "px4" else int(
                m.param2)
            if self.kind == "ardupilot" and mode == GUIDED and now < self.origin_after_s:
                return FAILED
            self.mode = mode
            return ACCEPTED
        if m.command == ARM and m.param1 == 1:
            problem = self._arming_problem(now)
            if problem is not None:
                mav.statustext_send(4, problem.encode())
                return DENIED if self.kind == "px4" else FAILED
            self.armed_at = now
            self.events.append((now, "ARMED", self.mode))
        return ACCEPTED

    def _arming_problem(self, now: float) -> str | None:
        if self.kind == "ardupilot":
            return "PreArm: Need Position Estimate" if now < self.arm_after_s else None
        if self.mode == PX4_POSCTL:
            return "Arming denied: manual control lost"
        if self.mode == PX4_OFFBOARD and now - self.last_setpoint > 0.5:
            return "Arming denied: Resolve system health failures first"
        return None


ARDUCOPTER_PARAMS = {"GUID_OPTIONS": (0.0, INT32), "MOT_THST_HOVER": (0.31, REAL32),
                     "ATC_RATE_R_MAX": (90.0, REAL32), "ATC_RATE_P_MAX": (90.0, REAL32),
                     "ATC_RATE_Y_MAX": (0.0, REAL32), "ATC_ACCEL_R_MAX": (36000.0, REAL32),
                     "ATC_ACCEL_P_MAX": (36000.0, REAL32), "ATC_ACCEL_Y_MAX": (9000.0, REAL32),
                     "ANGLE_MAX": (3000.0, INT32), "ATC_ANG_RLL_P": (4.5, REAL32),
                     "ATC_ANG_PIT_P": (4.5, REAL32), "ATC_ANG_YAW_P": (4.5, REAL32)}
PX4_PARAMS = {"MPC_THR_HOVER": (0.27, REAL32), "MC_ROLLRATE_MAX": (30.0, REAL32),
              "MC_PITCHRATE_MAX": (30.0, REAL32), "MC_YAWRATE_MAX": (20.0, REAL32),
              "MPC_TILTMAX_AIR": (45.0, REAL32), "MPC_THR_MIN": (0.12, REAL32),
              "MPC_THR_MAX": (1.0, REAL32), "MC_AIRMODE": (0.0, INT32),
              "MC_ROLL_P": (6.5, REAL32), "MC_PITCH_P": (6.5, REAL32), "MC_YAW_P": (2.8, REAL32)}
