"""smc-offboard against the built-in SITL over MAVLink on 127.0.0.1 (marker ``loopback``).

Reproduction: in lockstep, with the SITL spawned at the scenario's initial state, a flight must
give the in-process ``smc-sim --actuator motors`` result at the same control rate (same
controller code, same actuator model, Euler rates differentiated from the attitude on both
sides): RMSE within 10 % or 2 mm, whichever is larger.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")
from offboard_helpers import INT32, serve_params, short_scenario  # noqa: E402
from pymavlink import mavutil  # noqa: E402

from smc_offboard.analysis.metrics import compute_metrics  # noqa: E402
from smc_offboard.cli.offboard import main  # noqa: E402
from smc_offboard.control import PAPER_CONTROLLERS as CONTROLLERS  # noqa: E402
from smc_offboard.core import params  # noqa: E402
from smc_offboard.sim.loop import simulate  # noqa: E402
from smc_offboard.wire import link  # noqa: E402

pytestmark = pytest.mark.loopback
REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def fly(capsys, tmp_path: Path, lockstep_params: Path) -> Callable[..., dict]:
    """``fly(*args)``: a lockstep flight from the scenario's initial state (parameters:
    ``lockstep_params``) of the paper's SOSMC unless ``--controller`` is given, its ``--json``
    metrics."""

    def run(*args: str) -> dict:
        out = tmp_path / "flight"
        rc = main(["--sitl", "--spawn", "scenario", "--no-land", "--json", "--quiet",
                   "--no-figures", "--params", str(lockstep_params), "--controller", "sosmc",
                   "--out", str(out), *args])
        captured = capsys.readouterr()
        assert rc == 0, captured.err
        assert (out / "flight.tlog").stat().st_size > 0
        return json.loads(captured.out.strip().splitlines()[-1])

    return run


def _sim(scenario: str | Path, controller: str, rate_hz: float) -> dict:
    sc = params.load_scenario(str(scenario))
    res = simulate(sc, controller, params.load_gains(controller), params.load_vehicle(),
                   params.load_position_loop(), "motors", round(1.0 / (rate_hz * sc.ts_s)),
                   euler_rates="differentiated")
    return compute_metrics(res.history, sc.name, controller)


def _assert_reproduces(flown: dict, sim: dict) -> None:
    for k in ("x", "y", "z", "psi"):
        a, b = flown["rmse"][k], sim["rmse"][k]
        assert abs(a - b) <= max(0.10 * b, 0.002), (k, a, b)


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["s1", "s2", "s3"])
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_lockstep_flight_reproduces_smc_sim_motors(fly, tmp_path, scenario, controller):
    """GIVEN the SITL spawned at the scenario's initial state WHEN flown at 250 Hz THEN the
    RMSE of x, y, z, psi equal the in-process motors simulation's (10 % or 2 mm). SOSMC flies
    the first 20 s (s1 whole; one whole period of s2's and s3's Viviani curve, whose second
    period retraces it), the other laws the first 10 s (s2's d3 pulse and four periods of
    s3's d4 included), both sides cut alike."""
    sc = short_scenario(tmp_path, scenario, 20.0 if controller == "sosmc" else 10.0)
    flown = fly("--scenario", str(sc), "--controller", controller)
    assert flown["completed"] and flown["link"]["messages_lost"] == 0
    _assert_reproduces(flown, _sim(sc, controller, 250.0))


@pytest.mark.parametrize("rate", [50.0, 1000.0])
def test_actuator_output_flies_at_50_and_1000_hz(fly, tmp_path, rate):
    sc = short_scenario(tmp_path, "s1", 6.0)
    flown = fly("--scenario", str(sc), "--rate", f"{rate:g}")
    assert flown["control_rate_hz"] == rate and flown["completed"]
    # no --output: the SITL's AUTOPILOT_VERSION (PX4 1.13) picked the actuator path
    assert flown["output"] == "actuator" and flown["autopilot_version"] == "1.13.3"
    assert flown["scenario_completed"] is True
    _assert_reproduces(flown, _sim(sc, "sosmc", rate))


def test_rates_output_flies_at_50_hz_through_the_sitl_inner_loop(fly, tmp_path):
    """SET_ATTITUDE_TARGET body rates + thrust (the PX4 >= 1.14 / ArduPilot path) tracks s1."""
    sc = short_scenario(tmp_path, "s1", 10.0)
    flown = fly("--scenario", str(sc), "--rate", "50", "--output", "rates")
    assert flown["completed"] and flown["output"] == "rates"
    assert flown["output_reason"] == "--output"
    assert flown["rmse"]["x"] < 0.1 and flown["rmse"]["y"] < 0.1 and flown["rmse"]["z"] < 0.6
    assert flown["settle_s"]["z"] is not None or flown["rmse"]["z"] < 0.6


def test_attitude_output_flies(fly, tmp_path):
    sc = short_scenario(tmp_path, "s1", 10.0)
    flown = fly("--scenario", str(sc), "--rate", "100", "--output", "attitude")
    # the SITL's PX4-style attitude P loop lags the flat-mapped reference: looser than rates
    assert flown["completed"] and flown["rmse"]["z"] < 0.6 and flown["rmse"]["x"] < 0.3


def test_from_the_ground_takeoff_fly_and_land(capsys, tmp_path, lockstep_params):
    """The embedded default: from the ground, take off (not scored), fly sosmc_hw, land,
    disarm; the figures are written."""
    sc = short_scenario(tmp_path, "s1", 4.0)
    out = tmp_path / "ground"
    rc = main(["--sitl", "--scenario", str(sc), "--rate", "100", "--json", "--quiet",
               "--params", str(lockstep_params), "--out", str(out)])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    m = json.loads(captured.out.strip().splitlines()[-1])
    assert m["completed"] and m["duration_s"] == pytest.approx(4.0, abs=0.011)
    assert m["controller"] == "sosmc_hw"
    for name in ("trajectory_3d", "errors", "controls", "sliding"):
        assert (out / f"{name}.png").stat().st_size > 10_000


def test_without_controller_it_flies_sosmc_hw_and_help_says_so(capsys, tmp_path,
                                                               lockstep_params):
    """GIVEN no --controller WHEN a flight is flown THEN the law is sosmc_hw: the log's
    "SMC start" line, metrics.json and history.npz name it; --help shows it as the default."""
    with pytest.raises(SystemExit):
        main(["--help"])
    assert "(default: sosmc_hw)" in " ".join(capsys.readouterr().out.split())
    sc = short_scenario(tmp_path, "s1", 2.0)
    out = tmp_path / "default"
    rc = main(["--sitl", "--spawn", "scenario", "--no-land", "--scenario", str(sc), "--json",
               "--quiet", "--no-figures", "--params", str(lockstep_params), "--out", str(out)])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    assert json.loads(captured.out.strip().splitlines()[-1])["controller"] == "sosmc_hw"
    assert " sosmc_hw: RMSE x/y/z " in captured.err
    texts: list[str] = []
    for _, msg in link.LogStream(out / "flight.tlog"):
        if msg.get_type() == "STATUSTEXT":
            if msg.id and msg.chunk_seq:
                texts[-1] += link.statustext_str(msg)
            else:
                texts.append(link.statustext_str(msg))
    start = [t for t in texts if t.startswith("SMC start")]
    assert len(start) == 1 and " controller=sosmc_hw " in start[0], texts
    with np.load(out / "history.npz") as h:
        assert str(h["meta_controller"]) == "sosmc_hw"


# ---------------------------------------------------------------------------- safety paths
def test_no_autopilot_is_a_clear_error_within_the_timeout(capsys, tmp_path):
    t0 = time.monotonic()
    rc = main(["--connect", "udpin:127.0.0.1:0", "--heartbeat-timeout", "1", "--quiet",
               "--out", str(tmp_path)])
    assert rc == 3
    assert time.monotonic() - t0 < 3.0
    err = capsys.readouterr().err.strip()
    assert "no autopilot heartbeat on udpin:127.0.0.1:0 within 1 s" in err
    assert len(err.splitlines()) == 1


class FakeArduCopter(threading.Thread):
    """HEARTBEAT autopilot=3 (ArduPilotMega), ATTITUDE, LOCAL_POSITION_NED and
    GPS_GLOBAL_ORIGIN at 50 Hz, every COMMAND_LONG ACKed, GUID_OPTIONS = 8 (thrust as thrust)
    served; records what it receives."""

    def __init__(self, port: int) -> None:
        super().__init__(daemon=True)
        self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1,
                                               source_component=1)
        self.commands: list = []
        self.setpoint_types: set[str] = set()
        self.params = {"GUID_OPTIONS": (8.0, INT32)}
        self.stop = False

    def run(self) -> None:
        mav = self.conn.mav
        t0 = time.monotonic()
        next_hb = 0.0
        guided_at = None
        while not self.stop and time.monotonic() - t0 < 20:
            now = time.monotonic() - t0
            if guided_at is None and self._guided():
                guided_at = now
            if guided_at is not None and now - guided_at > 0.5:
                return  # go silent: the offboard must stop on lost telemetry
            if now >= next_hb:
                mav.heartbeat_send(2, 3, 1 | (128 if self._armed() else 0),
                                   4 if self._guided() else 0, 4)
                next_hb = now + 0.1
            ms = int(now * 1000)
            mav.attitude_send(ms, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            mav.local_position_ned_send(ms, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            mav.gps_global_origin_send(-353632610, 1491652300, 584000)
            end = time.monotonic() + 0.02
            while (m := self._recv(end)) is not None:
                if serve_params(mav, m, self.params, bytewise=False):
                    continue
                if m.get_type() == "COMMAND_LONG":
                    self.commands.append(m)
                    mav.command_ack_send(m.command, 0)
                elif m.get_type().startswith("SET_"):
                    self.setpoint_types.add(m.get_type())

    def _recv(self, until: float):
        return self.conn.recv_match(blocking=True, timeout=max(0.0, until - time.monotonic()))

    def _armed(self) -> bool:
        return any(c.command == 400 and c.param1 == 1 for c in self.commands)

    def _guided(self) -> bool:
        return any(c.command == 176 and c.param2 == 4 for c in self.commands)


def _ardupilot_flight(tmp_path: Path, output: str) -> tuple[int, FakeArduCopter]:
    listener = mavutil.mavlink_connection("udpin:127.0.0.1:0")
    port = listener.port.getsockname()[1]
    listener.close()
    fake = FakeArduCopter(port)
    fake.start()
    try:
        rc = main(["--connect", f"udpin:127.0.0.1:{port}", "--output", output, "--rate", "50",
                   "--telemetry-timeout", "1", "--quiet", "--no-figures", "--controller", "sosmc",
                   "--out", str(tmp_path)])
    finally:
        fake.stop = True
        fake.join(5)
    return rc, fake


def test_ardupilot_heartbeat_gets_guided_requested(tmp_path, capsys):
    """GIVEN an autopilot whose HEARTBEAT says ArduPilotMega WHEN the offboard takes control
    THEN it arms and asks for GUIDED (custom mode 4) and streams SET_ATTITUDE_TARGET."""
    rc, fake = _ardupilot_flight(tmp_path, "rates")
    modes = [c for c in fake.commands if c.command == 176]
    assert modes and modes[0].param1 == 1 and modes[0].param2 == 4
    assert any(c.command == 400 and c.param1 == 1 for c in fake.commands)
    assert "SET_ATTITUDE_TARGET" in fake.setpoint_types
    assert "SET_ACTUATOR_CONTROL_TARGET" not in fake.setpoint_types
    assert rc == 3  # the fake goes silent after GUIDED: the flight ends on lost telemetry


def test_ardupilot_refuses_actuator_output_before_arming(tmp_path, capsys):
    rc, fake = _ardupilot_flight(tmp_path, "actuator")
    assert rc == 2
    assert "ArduPilot does not take SET_ACTUATOR_CONTROL_TARGET" in capsys.readouterr().err
    assert not any(c.command == 400 for c in fake.commands)


def _realtime_pair(tmp_path: Path, *offboard_args: str):
    """An smc-offboard process and a real-time SITL; a GCS client watches the SITL."""
    gcs = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=255)
    listener = mavutil.mavlink_connection("udpin:127.0.0.1:0")
    api_port = listener.port.getsockname()[1]
    listener.close()
    off = subprocess.Popen([sys.executable, "-m", "smc_offboard.cli.offboard", "--connect",
                            f"udpin:127.0.0.1:{api_port}", "--rate", "100", "--quiet",
                            "--no-figures", "--out", str(tmp_path), *offboard_args],
                           stderr=subprocess.PIPE, text=True)
    sitl = subprocess.Popen([sys.executable, "-m", "smc_sitl.cli", "--quiet", "--gcs-port",
                             "0", "--api-port", "0", "--api-remote", f"127.0.0.1:{api_port}",
                             "--gcs-remote", f"127.0.0.1:{gcs.port.getsockname()[1]}"])
    return gcs, off, sitl


def _wait_offboard(gcs, timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        hb = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
        if hb is not None and (hb.custom_mode >> 16) & 0xFF == 6:
            return True
    return False


def _stop(*procs: subprocess.Popen) -> None:
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGCONT)
            p.terminate()
            try:
                p.wait(5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def test_offboard_killed_mid_flight_sitl_leaves_offboard(tmp_path):
    """GIVEN a real-time flight in OFFBOARD WHEN the offboard process is killed (SIGKILL)
    THEN the SITL leaves OFFBOARD within COM_OF_LOSS_T (+ one step of slack) and says so."""
    loss_t = 1.0  # params/sitl.yaml COM_OF_LOSS_T
    gcs, off, sitl = _realtime_pair(tmp_path)
    try:
        assert _wait_offboard(gcs, 25.0), "never reached OFFBOARD"
        off.kill()
        t_kill = time.monotonic()
        text = None
        while time.monotonic() - t_kill < loss_t + 2.0:
            m = gcs.recv_match(type="STATUSTEXT", blocking=True, timeout=0.2)
            if m is not None and "offboard" in m.text.lower():
                text = m
                break
        assert text is not None, "no failsafe STATUSTEXT"
        assert time.monotonic() - t_kill <= loss_t + 0.3
        hb = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=2.0)
        assert hb is not None and (hb.custom_mode >> 16) & 0xFF != 6
    finally:
        _stop(off, sitl)
        gcs.close()


def test_telemetry_cut_offboard_stops_and_exits_non_zero(tmp_path):
    """GIVEN a real-time flight WHEN the autopilot stops talking (SITL frozen by SIGSTOP) THEN
    smc-offboard exits with code 3 and one line naming the lost telemetry."""
    gcs, off, sitl = _realtime_pair(tmp_path, "--telemetry-timeout", "0.5")
    try:
        assert _wait_offboard(gcs, 25.0), "never reached OFFBOARD"
        sitl.send_signal(signal.SIGSTOP)
        t_cut = time.monotonic()
        rc = off.wait(10)
        assert rc == 3
        assert time.monotonic() - t_cut < 3.0
        err = off.stderr.read()
        assert "telemetry lost" in err and "Traceback" not in err
        assert (tmp_path / "flight.tlog").stat().st_size > 0
    finally:
        _stop(off, sitl)
        gcs.close()


def test_sigterm_mid_flight_asks_for_land_and_keeps_the_log(tmp_path):
    """GIVEN a real-time flight in OFFBOARD WHEN smc-offboard gets SIGTERM THEN it asks the
    autopilot to land (AUTO.LAND in the next HEARTBEATs), exits 143 with one line, and the
    tlog holds the flight so far."""
    gcs, off, sitl = _realtime_pair(tmp_path)
    try:
        assert _wait_offboard(gcs, 25.0), "never reached OFFBOARD"
        off.send_signal(signal.SIGTERM)
        # it asks for LAND without waiting and writes what it has: beside two busy loops and
        # another worker's flights that took over 10 s of wall time (returncode 143 after it)
        assert off.wait(40) == 143
        err = off.stderr.read().strip().splitlines()
        assert err[0].startswith("smc-offboard: output actuator: PX4 1.13.3")  # the choice
        assert err[1:] == ["smc-offboard: terminated; asked the autopilot to land"], err
        end = time.monotonic() + 3.0
        landing = False
        while time.monotonic() < end and not landing:
            hb = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
            landing = hb is not None and hb.custom_mode == (4 << 16) | (6 << 24)
        assert landing, "the SITL was not asked to land"
        log = mavutil.mavlink_connection(str(tmp_path / "flight.tlog"))
        kinds = set()
        while (m := log.recv_match()) is not None:
            kinds.add(m.get_type())
        assert {"HEARTBEAT", "ATTITUDE", "SET_ACTUATOR_CONTROL_TARGET",
                "DEBUG_FLOAT_ARRAY"} <= kinds
    finally:
        _stop(off, sitl)
        gcs.close()


def test_smc_log_report_of_a_flight_equals_its_live_metrics(fly, capsys, tmp_path):
    """Round trip: the metrics ``smc-log report`` computes from a loopback flight's tlog agree
    with what the same flight printed live (``--json``) within 1 %."""
    from smc_offboard.cli.log import main as log_main

    sc = short_scenario(tmp_path, "s2", 6.0)
    live = fly("--scenario", str(sc), "--controller", "sosmc_hga")
    rc = log_main(["report", str(tmp_path / "flight" / "flight.tlog"), "--out",
                   str(tmp_path / "report"), "--json"])
    out = capsys.readouterr()
    assert rc == 0, out.err
    logged = json.loads(out.out.strip().splitlines()[-1])
    assert (logged["scenario"], logged["controller"]) == (live["scenario"], live["controller"])
    assert logged["control_rate_hz"] == 250.0 and logged["actuator"] == "mavlink:actuator"
    for group in ("rmse", "iae", "chattering"):
        for k, v in live[group].items():
            assert logged[group][k] == pytest.approx(v, rel=0.01, abs=1e-9), (group, k)
    for k in ("min", "max"):
        assert logged["thrust_n"][k] == pytest.approx(live["thrust_n"][k], rel=0.01)
    assert logged["duration_s"] == pytest.approx(live["duration_s"], rel=0.01)
    assert logged["saturated_fraction"] == pytest.approx(live["saturated_fraction"], abs=0.01)
