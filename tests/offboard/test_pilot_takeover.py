"""Issue 24 item 4: the pilot takes over. A real-time SITL flies the offboard's scenario; a
second client (the GCS link, as an RC mode switch would) changes the mode mid-scenario; the
offboard stops commanding at once (no setpoint, no command after the HEARTBEAT that says the new
mode), never asks for OFFBOARD / GUIDED again, writes the tlog, history and metrics and exits 1
with one line saying so. PX4 1.15 and ArduCopter personalities."""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

import pytest
from offboard_helpers import fast_ekf, main, mavutil, short_scenario
from realtime_sitl import ardupilot_sitl, free_tcp_port, free_udp_port, px4_sitl

from smc_offboard.core import params
from smc_offboard.wire import flight_modes as fm
from smc_offboard.wire import link

DO_SET_MODE = 176
PX4_HOLD = (4, 3)  # main, sub mode: AUTO.LOITER (the SITL has no RC for POSCTL)
ARDUCOPTER_LOITER = 5


class ModeSwitch(threading.Thread):
    """A GCS on ``gcs``: once the vehicle has been in the companion mode for ``after_s``, asks
    for ``params`` (DO_SET_MODE) until a HEARTBEAT shows the mode left; records the mode of
    every HEARTBEAT it sees afterwards."""

    def __init__(self, gcs, autopilot: int, mode_params: tuple[float, ...],
                 after_s: float) -> None:
        super().__init__(daemon=True)
        self.gcs, self.autopilot = gcs, autopilot
        self.mode_params, self.after_s = mode_params, after_s
        self.switched_at: float | None = None
        self.modes_after: list[int] = []
        self.stop = False

    def run(self) -> None:
        since = None
        while not self.stop:
            hb = self.gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=0.2)
            if hb is None or hb.get_srcComponent() != 1:
                continue
            in_mode = fm.is_offboard(self.autopilot, hb.custom_mode)
            if self.switched_at is not None:
                self.modes_after.append(hb.custom_mode)
                continue
            if in_mode and since is None:
                since = time.monotonic()
            if since is not None and time.monotonic() - since >= self.after_s:
                if not in_mode:
                    self.switched_at = time.monotonic()
                    continue
                p7 = (*self.mode_params, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)[:7]
                self.gcs.mav.command_long_send(1, 1, DO_SET_MODE, 0, *p7)


def _ours_after_the_switch(tlog: Path, autopilot: int) -> tuple[list[str], bool]:
    """What the offboard sent after the first HEARTBEAT out of the companion mode (that had
    been in it), and whether such a HEARTBEAT is in the log."""
    seen, left, sent = False, False, []
    for _, m in link.LogStream(tlog):
        kind = m.get_type()
        if kind == "HEARTBEAT" and m.get_srcComponent() == 1:
            in_mode = fm.is_offboard(autopilot, m.custom_mode)
            left = left or (seen and not in_mode)
            seen = seen or in_mode
        elif left and m.get_srcComponent() == link.OFFBOARD_COMPID and (
                kind.startswith("SET_") or kind == "COMMAND_LONG"):
            sent.append(kind if kind != "COMMAND_LONG" else f"COMMAND_LONG {m.command}")
    return sent, left


def _assert_taken_over(rc: int, err: str, out: Path, autopilot: int, sw: ModeSwitch,
                       mode_name: str) -> None:
    assert rc == 1, err
    assert sw.switched_at is not None
    lines = [ln for ln in err.splitlines() if "the pilot or its failsafe has the vehicle" in ln]
    assert len(lines) == 1 and f"(now {mode_name}) during the scenario" in lines[0], err
    assert lines[0].endswith("stopped commanding; nothing asked of the autopilot")
    sent, left = _ours_after_the_switch(out / "flight.tlog", autopilot)
    assert left and sent == [], sent
    assert not any(fm.is_offboard(autopilot, m) for m in sw.modes_after)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["scenario_completed"] is False and (out / "history.npz").exists()


@pytest.mark.loopback
def test_px4_1_15_mode_switch_mid_flight_hands_the_vehicle_over(tmp_path, capsys):
    """GIVEN PX4 1.15 (real time) flying s1 WHEN a GCS switches to Hold (AUTO.LOITER) 12 s after
    OFFBOARD
    THEN nothing more is sent, OFFBOARD is never asked again, results written, exit 1."""
    gcs = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=255)
    port = free_udp_port()
    sw = ModeSwitch(gcs, fm.MAV_AUTOPILOT_PX4, (1.0, *map(float, PX4_HOLD)), 12.0)
    sw.start()
    out = tmp_path / "out"
    try:
        with px4_sitl(port, "--px4-version", "1.15", "--gcs-remote",
                      f"127.0.0.1:{gcs.port.getsockname()[1]}"):
            rc = main(["--connect", f"udpin:127.0.0.1:{port}", "--rate", "100", "--quiet",
                       "--no-figures", "--out", str(out), "--scenario",
                       str(short_scenario(tmp_path, "s1", 40.0))])
            time.sleep(2.0)  # the SITL's HEARTBEATs after the offboard is gone
    finally:
        sw.stop = True
        sw.join(5)
        gcs.close()
    _assert_taken_over(rc, capsys.readouterr().err, out, fm.MAV_AUTOPILOT_PX4, sw, "AUTO.LOITER")


@pytest.mark.loopback
def test_arducopter_mode_switch_mid_flight_hands_the_vehicle_over(tmp_path, capsys):
    """GIVEN ArduCopter (real time, EKF after 1.5 s) flying s1 WHEN a GCS switches to LOITER
    15 s after GUIDED THEN the same: nothing more sent, GUIDED never asked again, exit 1."""
    gcs_port = free_udp_port()
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gcs_port}", source_system=255)
    port = free_tcp_port()
    d = fast_ekf(tmp_path, params.PARAMS_DIR)
    sw = ModeSwitch(gcs, fm.MAV_AUTOPILOT_ARDUPILOTMEGA, (1.0, float(ARDUCOPTER_LOITER)), 15.0)
    sw.start()
    out = tmp_path / "out"
    try:
        with ardupilot_sitl(port, "--params", str(d), "--vehicle", "ardupilot-quad", "--out",
                            f"udp:127.0.0.1:{gcs_port}"):
            rc = main(["--connect", f"tcp:127.0.0.1:{port}", "--rate", "100", "--quiet",
                       "--no-figures", "--out", str(out), "--vehicle", "ardupilot-quad",
                       "--set-guid-options", "--scenario",
                       str(short_scenario(tmp_path, "s1", 40.0))])
            time.sleep(2.0)
    finally:
        sw.stop = True
        sw.join(5)
        gcs.close()
    _assert_taken_over(rc, capsys.readouterr().err, out, fm.MAV_AUTOPILOT_ARDUPILOTMEGA, sw,
                       "LOITER")
