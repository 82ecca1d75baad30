"""The output path chosen from the autopilot's answer, against a fake autopilot on 127.0.0.1
(marker ``loopback``): PX4 answering AUTOPILOT_VERSION 1.13 / 1.15, a PX4 that does not
answer, an ArduPilot HEARTBEAT. The fake parses and sends real MAVLink through pymavlink."""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path

import pytest

os.environ.setdefault("MAVLINK20", "1")
from offboard_helpers import INT32, REAL32, serve_params  # noqa: E402
from pymavlink import mavutil  # noqa: E402

from smc_offboard.cli.offboard import main  # noqa: E402
from smc_offboard.offboard.autopilot import FirmwareVersion  # noqa: E402

pytestmark = pytest.mark.loopback

PX4, ARDUPILOT = 12, 3
REQUEST_MESSAGE, REQUEST_CAPABILITIES = 512, 520
UNSUPPORTED = 3


class FakeAutopilot(threading.Thread):
    """HEARTBEAT (PX4 or ArduPilot) at 10 Hz, ATTITUDE and LOCAL_POSITION_NED at 50 Hz; ACKs
    every COMMAND_LONG; answers a request for AUTOPILOT_VERSION with ``version`` (None: a PX4
    that refuses MAV_CMD_REQUEST_MESSAGE and accepts REQUEST_AUTOPILOT_CAPABILITIES but never
    sends the message). Serves the parameters the offboard reads (PX4's MPC_THR_HOVER, rate
    limits and offboard-loss parameters, both releases' for a PX4 that reports no version;
    ArduPilot's GUID_OPTIONS = 8) and, as ArduPilot, GPS_GLOBAL_ORIGIN. Goes silent
    0.3 s after the mode switch (the flight then ends on lost telemetry); records the commands
    and the setpoints it received."""

    def __init__(self, port: int, autopilot: int, version: FirmwareVersion | None) -> None:
        super().__init__(daemon=True)
        self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1,
                                               source_component=1)
        self.autopilot, self.version = autopilot, version
        self.commands: list = []
        self.command_times: list[float] = []
        self.setpoints: list[tuple[float, str]] = []
        self.stop = False
        self.t0 = time.monotonic()
        self.params = ({"GUID_OPTIONS": (8.0, INT32)} if autopilot == ARDUPILOT else
                       {"MPC_THR_HOVER": (0.263, REAL32), "MC_ROLLRATE_MAX": (220.0, REAL32),
                        "MC_PITCHRATE_MAX": (220.0, REAL32), "MC_YAWRATE_MAX": (200.0, REAL32),
                        "MPC_TILTMAX_AIR": (45.0, REAL32), "MPC_THR_MIN": (0.12, REAL32),
                        "MPC_THR_MAX": (1.0, REAL32), "MC_AIRMODE": (0.0, INT32),
                        "MC_ROLL_P": (6.5, REAL32), "MC_PITCH_P": (6.5, REAL32),
                        "MC_YAW_P": (2.8, REAL32), "COM_OF_LOSS_T": (1.0, REAL32),
                        "COM_OBL_ACT": (0.0, INT32), "COM_OBL_RC_ACT": (0.0, INT32)})

    def run(self) -> None:
        mav = self.conn.mav
        next_hb, switched_at = 0.0, None
        while not self.stop and time.monotonic() - self.t0 < 20:
            now = time.monotonic() - self.t0
            if switched_at is None and any(c.command == 176 for c in self.commands):
                switched_at = now
            if switched_at is not None and now - switched_at > 0.3:
                return
            armed = any(c.command == 400 and c.param1 == 1 for c in self.commands)
            mode = (6 << 16) if self.autopilot == PX4 else 4
            if now >= next_hb:
                mav.heartbeat_send(2, self.autopilot, 1 | (128 if armed else 0),
                                   mode if switched_at is not None else 0, 4)
                next_hb = now + 0.1
            ms = int(now * 1000)
            mav.attitude_send(ms, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            mav.local_position_ned_send(ms, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            if self.autopilot == ARDUPILOT:
                mav.gps_global_origin_send(-353632610, 1491652300, 584000)
            end = time.monotonic() + 0.02
            while (m := self.conn.recv_match(blocking=True,
                                             timeout=max(0.0, end - time.monotonic()))):
                if serve_params(mav, m, self.params, bytewise=self.autopilot == PX4):
                    continue
                if m.get_type() == "COMMAND_LONG":
                    self._command(m, now)
                elif m.get_type().startswith("SET_"):
                    self.setpoints.append((now, m.get_type()))

    def _command(self, m, now: float) -> None:
        self.commands.append(m)
        self.command_times.append(now)
        wants_version = ((m.command == REQUEST_MESSAGE and int(m.param1) == 148)
                         or m.command == REQUEST_CAPABILITIES)
        if wants_version and self.version is None and m.command == REQUEST_MESSAGE:
            self.conn.mav.command_ack_send(m.command, UNSUPPORTED)
            return
        self.conn.mav.command_ack_send(m.command, 0)
        if wants_version and self.version is not None:
            self.conn.mav.autopilot_version_send(0, self.version.encode(), 0, 0, 0,
                                                 [0] * 8, [0] * 8, [0] * 8, 0, 0, 0)


def _fly(tmp_path: Path, autopilot: int, version: FirmwareVersion | None,
         *args: str) -> tuple[int, FakeAutopilot]:
    listener = mavutil.mavlink_connection("udpin:127.0.0.1:0")
    port = listener.port.getsockname()[1]
    listener.close()
    fake = FakeAutopilot(port, autopilot, version)
    fake.start()
    try:
        rc = main(["--connect", f"udpin:127.0.0.1:{port}", "--rate", "50",
                   "--telemetry-timeout", "0.5", "--quiet", "--no-figures",
                   "--controller", "sosmc", "--out", str(tmp_path), *args])
    finally:
        fake.stop = True
        fake.join(5)
    return rc, fake


def _kinds(fake: FakeAutopilot) -> set[str]:
    return {k for _, k in fake.setpoints}


def _version_requests(fake: FakeAutopilot) -> list[int]:
    return [c.command for c in fake.commands
            if c.command == REQUEST_CAPABILITIES
            or (c.command == REQUEST_MESSAGE and int(c.param1) == 148)]


@pytest.mark.parametrize("version, mode, setpoint, says", [
    (FirmwareVersion(1, 13, 3), "actuator", "SET_ACTUATOR_CONTROL_TARGET",
     "PX4 1.13.3 takes SET_ACTUATOR_CONTROL_TARGET"),
    (FirmwareVersion(1, 15, 0), "rates", "SET_ATTITUDE_TARGET",
     "PX4 1.15.0 has no SET_ACTUATOR_CONTROL_TARGET (removed in 1.14)"),
])
def test_px4_version_picks_the_output(tmp_path, capsys, version, mode, setpoint, says):
    """GIVEN a PX4 answering AUTOPILOT_VERSION WHEN no --output is given THEN the offboard
    asks for it (REQUEST_MESSAGE 148) after the HEARTBEAT, says on one stderr line what it
    chose and why, and streams only that setpoint."""
    rc, fake = _fly(tmp_path, PX4, version)
    err = capsys.readouterr().err.splitlines()
    assert err[0] == f"smc-offboard: output {mode}: {says}" + (
        " (PX4 <= 1.13)" if mode == "actuator" else ": SET_ATTITUDE_TARGET body rates")
    assert _version_requests(fake) == [REQUEST_MESSAGE]
    assert _kinds(fake) == {setpoint}
    assert any(c.command == 400 and c.param1 == 1 for c in fake.commands)
    assert rc == 3  # the fake went silent after the mode switch


@pytest.mark.alone  # its 2.3 s wall-clock bound: 2.36 s with the other xdist worker's flights
def test_px4_without_a_version_falls_back_then_flies_rates_within_the_bound(tmp_path, capsys):
    """GIVEN a PX4 that refuses REQUEST_MESSAGE and never sends AUTOPILOT_VERSION WHEN no
    --output is given THEN REQUEST_AUTOPILOT_CAPABILITIES is tried, and within 2 s (plus a
    step) the offboard says so and streams SET_ATTITUDE_TARGET body rates."""
    rc, fake = _fly(tmp_path, PX4, None)
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("smc-offboard: output rates: PX4 did not report its version "
                             "within 2 s")
    assert _version_requests(fake) == [REQUEST_MESSAGE, REQUEST_CAPABILITIES]
    assert _kinds(fake) == {"SET_ATTITUDE_TARGET"}
    asked = fake.command_times[0]  # the first command is the request, the first setpoint
    assert 1.9 < fake.setpoints[0][0] - asked < 2.3  # follows the 2 s wait
    assert rc == 3


def test_ardupilot_heartbeat_picks_rates_without_asking_the_version(tmp_path, capsys):
    rc, fake = _fly(tmp_path, ARDUPILOT, None)
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("smc-offboard: output rates: ArduPilot takes SET_ATTITUDE_TARGET")
    assert _version_requests(fake) == []
    assert _kinds(fake) == {"SET_ATTITUDE_TARGET"}
    modes = [c for c in fake.commands if c.command == 176]
    assert modes and modes[0].param2 == 4  # GUIDED
    assert rc == 3


def test_explicit_actuator_on_px4_1_15_is_refused_before_arming(tmp_path, capsys):
    rc, fake = _fly(tmp_path, PX4, FirmwareVersion(1, 15, 0), "--output", "actuator")
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "PX4 1.15.0 does not take SET_ACTUATOR_CONTROL_TARGET" in err[0]
    assert not any(c.command == 400 for c in fake.commands) and not fake.setpoints
