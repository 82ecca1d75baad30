"""The shared ArduCopter flight (``../shared/data/logs/arducopter-sitl-smc-offboard-rates-s1``)
replayed into ``smc-sitl --autopilot ardupilot``, and what ArduCopter's own DataFlash log of it
shows.

:func:`read_commands` takes the SET_ATTITUDE_TARGETs smc-offboard sent (its tlog, component
191) with their times relative to its arming command; :class:`Replay` drives them into a
lockstep SITL on the same clock: armed, GUIDED and LAND asked at the logged offsets, and between
them each lockstep step gets the last target the offboard had sent by that time (a zero-order
hold on the SITL's step, finer than the logged ~6 ms stream). :func:`read_dataflash` gives the
real ArduCopter's attitude and motor outputs over the same GUIDED window.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from smc_offboard.logs.dataflash import _Index  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "logs"))
from smclog_helpers import SHARED_LOGS  # noqa: E402  (the shared logs' one location)

mav = mavutil.mavlink
FLIGHT = "arducopter-sitl-smc-offboard-rates-s1"
OFFBOARD_COMPID = 191
ARM, SET_MODE = 400, 176
GUIDED, LAND = 4, 9
#: Targets sent ahead of the telemetry read back: the SITL steps while the client reads (one
#: ordered TCP stream: a command is still handled after exactly the targets sent before it).
WINDOW = 32
#: The personality's motor PWM over ArduCopter's output range, as the real log's RCOU is read
#: (:func:`read_dataflash`'s ``top``): MOT_PWM_MIN 1000 us and MOT_PWM_MIN + MOT_SPIN_MAX 0.95
#: x (MOT_PWM_MAX 2000 - MOT_PWM_MIN), the defaults the shared log's PARM holds.
PWM_MIN_US, PWM_TOP_US = 1000.0, 1950.0


def shared_log(suffix: str) -> Path:
    """The shared flight's ``.tlog`` or ``.bin``; a missing file fails (not skips) the test."""
    path = SHARED_LOGS / f"{FLIGHT}{suffix}"
    if not path.is_file():
        raise FileNotFoundError(f"the shared ArduCopter flight is missing: expected {path}")
    return path


@dataclass(frozen=True)
class LoggedCommands:
    """What smc-offboard sent, times in seconds of its tlog."""

    t_s: np.ndarray
    targets: list[Any]
    arm_s: float
    guided_s: float
    land_s: float

    def at(self, t_s: float) -> Any:
        """The last target sent at or before ``t_s``."""
        return self.targets[max(int(np.searchsorted(self.t_s, t_s, side="right")) - 1, 0)]


def read_commands(path: Path) -> LoggedCommands:
    conn = mavutil.mavlink_connection(str(path), dialect="common")
    times: list[float] = []
    targets: list[Any] = []
    arm = guided = land = None
    try:
        while True:
            m = conn.recv_match(type=["SET_ATTITUDE_TARGET", "COMMAND_LONG"])
            if m is None:
                break
            if m.get_srcComponent() != OFFBOARD_COMPID:
                continue
            t = float(m._timestamp)
            if m.get_type() == "SET_ATTITUDE_TARGET":
                times.append(t)
                targets.append(m)
            elif m.command == ARM and m.param1 == 1.0 and arm is None:
                arm = t
            elif m.command == SET_MODE and m.param2 == GUIDED and guided is None:
                guided = t
            elif m.command == SET_MODE and m.param2 == LAND and land is None:
                land = t
    finally:
        conn.close()
    assert arm is not None and guided is not None and land is not None, "no arm/GUIDED/LAND"
    return LoggedCommands(np.array(times), targets, arm, guided, land)


@dataclass(frozen=True)
class Flown:
    """A flight's GUIDED window: attitude (rad) and motor outputs (0 = off .. 1 = the
    autopilot's maximum), times in seconds since GUIDED."""

    t_s: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    motors_t_s: np.ndarray
    motors: np.ndarray  # (samples, 4)

    @property
    def tilt(self) -> np.ndarray:
        """The body z axis's angle from the vertical, arccos(cos roll cos pitch): beyond pi/2
        upside down (free of how the Euler angles are wrapped)."""
        return np.arccos(np.clip(np.cos(self.roll) * np.cos(self.pitch), -1.0, 1.0))

    def first_s(self, tilt_rad: float) -> float:
        """When the tilt first went beyond ``tilt_rad`` (inf: never)."""
        k = np.flatnonzero(self.tilt > tilt_rad)
        return float(self.t_s[k[0]]) if len(k) else float("inf")

    def share_beyond(self, tilt_rad: float) -> float:
        return float(np.mean(self.tilt > tilt_rad))

    @property
    def motor_at_max(self) -> float:
        """The share of motor samples in which some motor was at its maximum output."""
        return float(np.mean(np.any(self.motors >= 0.999, axis=1)))


def read_dataflash(path: Path) -> Flown:
    """ANG (the 400 Hz attitude) and RCOU over MOT_PWM_MIN..(MIN + MOT_SPIN_MAX of the range)
    between ArduCopter's MODE GUIDED and MODE LAND records."""
    ix = _Index(path, None)
    try:
        mode, ang, rcou, parm = (ix.decode(n) for n in ("MODE", "ANG", "RCOU", "PARM"))
    finally:
        ix.close()
    assert mode is not None and ang is not None and rcou is not None and parm is not None
    names = [bytes(n).rstrip(b"\0").decode() for n in parm["Name"]]
    value = dict(zip(names, parm["Value"].astype(float)))
    t_mode = mode["TimeUS"] * 1e-6
    t0 = float(t_mode[mode["ModeNum"] == GUIDED][0])
    t1 = float(t_mode[mode["ModeNum"] == LAND][0])
    ta = ang["TimeUS"] * 1e-6
    wa = (ta >= t0) & (ta < t1)
    tr = rcou["TimeUS"] * 1e-6
    wr = (tr >= t0) & (tr < t1)
    lo = value["MOT_PWM_MIN"]
    top = lo + value["MOT_SPIN_MAX"] * (value["MOT_PWM_MAX"] - lo)
    pwm = np.c_[tuple(rcou[f"C{i}"][wr].astype(float) for i in range(1, 5))]
    return Flown(ta[wa] - t0, np.radians(ang["Roll"][wa]), np.radians(ang["Pitch"][wa]),
                 tr[wr] - t0, (pwm - lo) / (top - lo))


def start_sitl(params: Path, step_ms: int) -> tuple[subprocess.Popen[str], str]:
    """``smc-sitl --autopilot ardupilot --vehicle ardupilot-quad --tcp 0 --lockstep`` with
    ``step_ms`` plant steps (1 ms) per target, and the ``tcp:`` URL it serves."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "smc_sitl.cli", "--autopilot", "ardupilot", "--tcp", "0",
         "--vehicle", "ardupilot-quad", "--lockstep", "--lockstep-steps", str(step_ms),
         "--quiet", "--params", str(params)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    url = proc.stdout.readline().strip()
    if not url.startswith("tcp:127.0.0.1:"):
        stop_sitl(proc)
        raise AssertionError(f"the SITL did not start: {url!r}")
    return proc, url


def stop_sitl(proc: subprocess.Popen[str]) -> None:
    """Terminate (kill after 5 s); a traceback on its stderr fails the test."""
    proc.terminate()
    try:
        _, err = proc.communicate(timeout=5)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
    assert "Traceback" not in err, err


class Replay:
    """A lockstep ArduCopter SITL (:func:`start_sitl`) and a pymavlink client on it."""

    def __init__(self, params: Path, step_s: float) -> None:
        self.step_ms = round(step_s * 1000)
        self.proc, url = start_sitl(params, self.step_ms)
        self.conn = mavutil.mavlink_connection(url, source_system=1,
                                               source_component=OFFBOARD_COMPID)
        self.texts: list[str] = []
        self.att: list[tuple[float, float, float]] = []
        self.servo: list[tuple[float, ...]] = []
        self.modes: list[int] = []
        self.in_flight = 0

    def _take(self, m: Any) -> None:
        kind = m.get_type()
        if kind == "ATTITUDE":
            self.in_flight = max(self.in_flight - 1, 0)
            self.att.append((m.time_boot_ms * 1e-3, m.roll, m.pitch))
        elif kind == "SERVO_OUTPUT_RAW":
            self.servo.append((m.time_usec * 1e-6, m.servo1_raw, m.servo2_raw, m.servo3_raw,
                               m.servo4_raw))
        elif kind == "STATUSTEXT":
            self.texts.append(m.text)
        elif kind == "HEARTBEAT" and m.get_srcComponent() == 1:
            self.modes.append(m.custom_mode)

    def recv(self, kind: str, timeout_s: float = 10.0, cond: Any = None) -> Any:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            m = self.conn.recv_match(blocking=True, timeout=0.2)
            if m is None:
                continue
            self._take(m)
            if m.get_type() == kind and (cond is None or cond(m)):
                return m
        raise AssertionError(f"no {kind} from the SITL within {timeout_s} s")

    def command(self, cmd: int, *p: float) -> int:
        q = list(p) + [0.0] * (7 - len(p))
        self.conn.mav.command_long_send(1, 1, cmd, 0, *q)
        return int(self.recv("COMMAND_ACK", cond=lambda m: m.command == cmd).result)

    def fly(self, log: LoggedCommands) -> Flown:
        """Streams on every step, the EKF's position estimate awaited (the clock stepped by the
        first logged target, which ArduCopter ignores before GUIDED), then the logged commands
        from arming to LAND, one lockstep step each."""
        for mid in (mav.MAVLINK_MSG_ID_ATTITUDE, mav.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW):
            assert self.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mid,
                                self.step_ms * 1000) == mav.MAV_RESULT_ACCEPTED
        self._await_ekf(log.at(log.arm_s))
        assert self.command(ARM, 1) == mav.MAV_RESULT_ACCEPTED, self.texts
        n_steps = int((log.land_s - log.arm_s) * 1000) // self.step_ms
        k_guided = int((log.guided_s - log.arm_s) * 1000) // self.step_ms
        k_armed = len(self.att)
        t_guided = None
        for k in range(n_steps):
            if k == k_guided:
                assert self.command(SET_MODE, 1, GUIDED) == mav.MAV_RESULT_ACCEPTED, self.texts
                t_guided = self.att[-1][0]
            self._step(log.at(log.arm_s + k * self.step_ms * 1e-3))
        assert self.command(SET_MODE, 1, LAND) == mav.MAV_RESULT_ACCEPTED
        assert t_guided is not None
        a = np.array(self.att[k_armed:])
        s = np.array([row for row in self.servo if row[0] >= t_guided])
        w = a[:, 0] >= t_guided
        return Flown(a[w, 0] - t_guided, a[w, 1], a[w, 2], s[:, 0] - t_guided,
                     (s[:, 1:] - PWM_MIN_US) / (PWM_TOP_US - PWM_MIN_US))

    def _await_ekf(self, target: Any, timeout_s: float = 60.0) -> None:
        """Step the clock with ``target`` until the EKF uses GPS (its own simulated timeline)."""
        end = time.monotonic() + timeout_s
        while not any("is using GPS" in t for t in self.texts):
            if time.monotonic() > end:
                raise AssertionError(f"the EKF did not use GPS within {timeout_s} s")
            self._step(target)

    def _step(self, target: Any) -> None:
        """One target = one lockstep step = one ATTITUDE (the stream's period is the step)."""
        self.conn.mav.send(target)
        self.in_flight += 1
        while self.in_flight > WINDOW:
            self.recv("ATTITUDE")

    def close(self) -> None:
        self.conn.close()
        stop_sitl(self.proc)
