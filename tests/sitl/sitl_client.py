"""Loopback test client: pymavlink clients on random ports, setpoint builders, lockstep driver.

Each client binds ``udpin:127.0.0.1:0`` first and the SITL is told to speak to it, as PX4 SITL
speaks to 14550 / 14540; the SITL's own ports are ephemeral, so tests can run in parallel.
"""

from __future__ import annotations

import math
import os
import socket
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

mavutil.set_dialect("common")
mav = mavutil.mavlink

SYSID = 1
HOVER_THROTTLE = 1.32 * 9.81 / (4 * 9.9865e-6 * 1110.0**2)


class Client:
    """A pymavlink client on one SITL link (ground station or offboard computer)."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.conn = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=255,
                                               source_component=190)
        self.port = self.conn.port.getsockname()[1]
        self.conn.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        self.log: list = []

    def close(self) -> None:
        self.conn.close()

    def recv(self, types: str | list[str], timeout: float = 5.0,
             cond: Callable | None = None):
        """The next message of ``types`` (satisfying ``cond``) within ``timeout`` s, else None."""
        end = time.monotonic() + timeout
        while True:
            left = end - time.monotonic()
            if left <= 0:
                return None
            m = self.conn.recv_match(type=types, blocking=True, timeout=min(left, 0.5))
            if m is not None and (cond is None or cond(m)):
                return m

    def drain(self) -> None:
        while self.conn.recv_match(blocking=False) is not None:
            pass

    def send(self, msg) -> None:
        self.conn.mav.send(msg)

    def stream(self, msg, duration_s: float, period_s: float = 0.02) -> None:
        """Send ``msg`` every ``period_s`` for ``duration_s``, reading (and dropping) what
        arrives meanwhile so that the socket buffer never overflows."""
        end = time.monotonic() + duration_s
        while time.monotonic() < end:
            self.send(msg)
            self.drain()
            time.sleep(period_s)

    def command(self, cmd: int, *params: float, timeout: float = 3.0, use_int: bool = False):
        """COMMAND_LONG (or COMMAND_INT) -> the matching COMMAND_ACK's result, None if none."""
        p = list(params) + [0.0] * (7 - len(params))
        self.drain()  # a full socket buffer would drop the ACK
        if use_int:
            self.conn.mav.command_int_send(SYSID, 1, mav.MAV_FRAME_GLOBAL, cmd, 0, 0, *p[:4],
                                           int(p[4]), int(p[5]), p[6])
        else:
            self.conn.mav.command_long_send(SYSID, 1, cmd, 0, *p)
        ack = self.recv("COMMAND_ACK", timeout, lambda m: m.command == cmd)
        return None if ack is None else ack.result

    def set_interval(self, msg_id: int, interval_us: float) -> int | None:
        return self.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, interval_us)

    def set_mode(self, main: int, sub: int = 0) -> int | None:
        return self.command(mav.MAV_CMD_DO_SET_MODE, 1, main, sub)

    def arm(self, arm: bool = True, force: bool = False, timeout: float = 3.0) -> int | None:
        return self.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1 if arm else 0,
                            21196 if force else 0, timeout=timeout)


@dataclass
class SitlProcess:
    proc: subprocess.Popen
    gcs: Client
    api: Client


def actuator_sp(roll: float = 0.0, pitch: float = 0.0, yaw: float = 0.0,
                throttle: float = 0.0):
    return mav.MAVLink_set_actuator_control_target_message(
        0, 0, SYSID, 1, [roll, pitch, yaw, throttle, 0, 0, 0, 0])


def attitude_sp(roll: float = 0.0, pitch: float = 0.0, yaw: float = 0.0,
                thrust: float = HOVER_THROTTLE, rates=None):
    """Attitude (NED/FRD Euler, rad) + thrust; with ``rates`` (FRD) a body-rate setpoint."""
    if rates is not None:
        return mav.MAVLink_set_attitude_target_message(0, SYSID, 1, 128, [1, 0, 0, 0], *rates,
                                                       thrust)
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    q = [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
         cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]
    return mav.MAVLink_set_attitude_target_message(0, SYSID, 1, 7, q, 0, 0, 0, thrust)


def position_sp(north: float, east: float, down: float, yaw: float = 0.0):
    return mav.MAVLink_set_position_target_local_ned_message(
        0, SYSID, 1, mav.MAV_FRAME_LOCAL_NED, 0b1001_1111_1000, north, east, down,
        0, 0, 0, 0, 0, 0, yaw, 0)


class Lockstep:
    """Drive a lockstep SITL: one setpoint -> N plant steps -> one LOCAL_POSITION_NED tick."""

    def __init__(self, client: Client, steps: int, dt_ms: int = 1) -> None:
        self.c = client
        self.period_us = steps * dt_ms * 1000
        for mid in (mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, mav.MAVLINK_MSG_ID_ATTITUDE):
            assert client.set_interval(mid, self.period_us) == mav.MAV_RESULT_ACCEPTED
        self.pos = None
        self.att = None
        self.log: list[tuple] = []

    def fly(self, n: int, make_sp: Callable[[int], object]) -> None:
        """Send ``n`` setpoints ``make_sp(i)``, each after the previous one's tick."""
        for i in range(n):
            self.c.send(make_sp(i))
            while True:
                m = self.c.recv(["LOCAL_POSITION_NED", "ATTITUDE"], 5.0)
                assert m is not None, "lockstep SITL stopped answering"
                self.log.append(tuple(m.to_dict().items()))
                if m.get_type() == "ATTITUDE":
                    self.att = m
                else:
                    self.pos = m
                    break

    def offboard(self, make_sp: Callable[[int], object], prestream: int) -> None:
        """Pre-stream ``prestream`` setpoints, switch to OFFBOARD, arm."""
        self.fly(prestream, make_sp)
        assert self.c.set_mode(6) == mav.MAV_RESULT_ACCEPTED
        assert self.c.arm() == mav.MAV_RESULT_ACCEPTED


