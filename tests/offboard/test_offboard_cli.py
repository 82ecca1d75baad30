"""smc-offboard's command line without a flight: bad inputs, --help, --version, the status
line, the choice of the output path from the autopilot's identity and version."""

from __future__ import annotations

import io
import re
import shutil
from pathlib import Path

import pytest
import yaml

from smc_offboard.cli import offboard as cli
from smc_offboard.core import params
from smc_offboard.offboard.autopilot import (
    FirmwareVersion,
    actuator_refusal,
    choose_output,
)
from smc_offboard.offboard.config import FlightConfig
from smc_offboard.offboard.flight import OffboardFlight
from smc_offboard.wire import flight_modes as fm


def _run(argv: list[str]) -> int:
    """main's exit code, also when argparse exits."""
    try:
        return cli.main(argv)
    except SystemExit as exc:
        return int(exc.code or 0)


def _one_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "Traceback" not in err[0]
    return err[0]


# ------------------------------------------------------------------------------ bad inputs
@pytest.mark.parametrize("argv, says", [
    (["--udp", "99999"], "port 99999 is not within 0..65535"),
    (["--udp", "-1"], "port -1 is not within 0..65535"),
    (["--udp", "x"], "not a port number"),
    (["--connect", "garbage:foo"], "--connect garbage:foo: not a connection string"),
    (["--connect", "udpin:0.0.0.0:foo"], "the port must be a number within 0..65535"),
    (["--connect", "udpout:127.0.0.1:70000"], "the port must be a number within 0..65535"),
    (["--connect", "udpin:192.0.2.1:14550"], "cannot open udpin:192.0.2.1:14550"),  # not ours
    (["--scenario", "nosuch"],
     "unknown scenario 'nosuch' (known: identify, s1, s2, s3, viviani; or a .yaml path)"),
    (["--rate", "fast"], "argument --rate: invalid float value"),
    (["--heartbeat-timeout", "0"], "--heartbeat-timeout must be > 0 s"),
])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(capsys, tmp_path, argv, says):
    """GIVEN a bad option value WHEN smc-offboard starts THEN one line naming it, exit 2, and
    no --out directory (no empty flight.tlog)."""
    out = tmp_path / "out"
    assert _run([*argv, "--quiet", "--out", str(out)]) == 2
    assert says in _one_line(capsys)
    assert not out.exists()


def test_a_typo_in_sitl_yaml_is_one_line_exit_2_before_anything_starts(capsys, tmp_path):
    """GIVEN sitl.yaml with a misspelt key WHEN --sitl THEN the ParamError names the file and
    key on one line, exit 2, no SITL child and no flight.tlog."""
    p = tmp_path / "params"
    shutil.copytree(params.PARAMS_DIR, p)
    d = yaml.safe_load((p / "sitl.yaml").read_text())
    d["ratez"] = d.pop("rates")
    (p / "sitl.yaml").write_text(yaml.safe_dump(d))
    out = tmp_path / "out"
    assert _run(["--sitl", "--params", str(p), "--quiet", "--out", str(out)]) == 2
    line = _one_line(capsys)
    assert "sitl.yaml" in line and "ratez: unknown key" in line
    assert not out.exists()


def test_out_naming_an_existing_file_is_one_line_exit_2_and_leaves_it(capsys, tmp_path):
    f = tmp_path / "notes.txt"
    f.write_text("mine\n")
    assert _run(["--udp", "0", "--quiet", "--out", str(f)]) == 2
    assert "is a file, not a directory" in _one_line(capsys)
    assert f.read_text() == "mine\n"


def test_a_new_flight_removes_the_previous_flights_results(capsys, tmp_path):
    """GIVEN --out holding a previous flight's metrics and figures WHEN a flight starts and
    fails (no heartbeat) THEN none of them is left to be taken for this flight's."""
    for name in cli.OUTPUT_FILES:
        (tmp_path / name).write_text("old")
    (tmp_path / "mine.txt").write_text("kept")
    assert _run(["--connect", "udpin:127.0.0.1:0", "--heartbeat-timeout", "0.3", "--quiet",
                 "--out", str(tmp_path)]) == 3
    assert "no autopilot heartbeat" in _one_line(capsys)
    assert not any((tmp_path / name).exists() for name in cli.OUTPUT_FILES)
    assert (tmp_path / "mine.txt").read_text() == "kept" and (tmp_path / "flight.tlog").exists()


# ---------------------------------------------------------------------------------- --help
def _help() -> str:
    return " ".join(cli.build_parser().format_help().split())  # unwrapped


def test_help_every_option_has_help_and_shows_its_default():
    parser = cli.build_parser()
    for action in parser._actions:
        if action.dest in ("help", "version"):
            continue
        name = action.option_strings[0]
        assert action.help, f"{name} has no help"
        documented = action.default is not None or name in ("--udp", "--output",
                                                             "--conditions", "--seed")
        if action.nargs != 0 and documented:  # an option with a value, and a default
            assert "(default: " in action.help, f"{name} does not show its default"
    text = _help()
    assert "``" not in text
    for shown in ("(default: runs/offboard)", "(default: 250)", "(default: 10)",
                  "(default: 1)", "(default: s1)", "(default: sosmc_hw)",
                  f"(default: {params.PARAMS_DIR})"):
        assert shown in text, shown


def test_help_epilog_lists_every_exit_code():
    text = _help()
    epilog = text[text.index("exit codes:"):]
    for code, meaning in ((0, "flown"), (1, "aborted"), (2, "usage"), (3, "link"),
                          (4, "controller fault"), (130, "Ctrl-C"), (143, "SIGTERM")):
        assert re.search(rf"\b{code} {meaning}", epilog), (code, epilog)


def test_version(capsys):
    assert _run(["--version"]) == 0
    assert re.fullmatch(r"smc-offboard \S+", capsys.readouterr().out.strip())


# ----------------------------------------------------------------------------- status line
class _NoPort:
    tlog = None
    address = "none"

    def send(self, msg) -> None:
        pass


def _flight(vehicle, gains, position_loop) -> OffboardFlight:
    sc = params.load_scenario("s1")
    return OffboardFlight(FlightConfig(sc, "sosmc"), _NoPort(), vehicle,  # type: ignore[arg-type]
                          gains["sosmc"], position_loop)


def _times(text: str) -> tuple[float, str]:
    m = re.search(r"t_flight=\s*([\d.]+) s\s+t_scenario=\s*(\S+)/20 s", text)
    assert m is not None, text
    return float(m.group(1)), m.group(2)


def test_status_line_shows_flight_and_scenario_time_labelled(vehicle, gains, position_loop):
    """GIVEN a flight whose first control step was at autopilot time 100 s THEN t_flight is
    the time since then in every phase and t_scenario the scenario clock (``-`` before it, the
    duration after it)."""
    f = _flight(vehicle, gains, position_loop)
    f.first_step_t, f.last_step_t, f.phase = 100.0, 105.32, "takeoff"
    assert _times(f.status_text()) == (5.32, "-")
    f.phase, f.phase_t0, f.last_step_t = "scenario", 110.61, 115.93
    assert _times(f.status_text()) == (15.93, "5.32")
    f.scenario_done, f.phase, f.phase_t0, f.last_step_t = True, "landing", 130.61, 131.93
    assert _times(f.status_text()) == (31.93, "20.00")
    assert " landing " in f.status_text()


def test_status_line_off_a_terminal_prints_each_phase_change_and_every_5_s(monkeypatch):
    err = io.StringIO()
    monkeypatch.setattr(cli.sys, "stderr", err)
    clock = [0.0]
    monkeypatch.setattr(cli.time, "monotonic", lambda: clock[0])
    s = cli._StatusLine(quiet=False)
    s("prestream 1", keep=True)
    s("prestream 2")  # within 5 s: not printed
    clock[0] = 1.0
    s("arm", keep=True)  # a phase change: printed at once
    clock[0] = 5.5
    s("arm 2")
    clock[0] = 7.0
    s("arm 3")
    clock[0] = 11.0
    s("arm 4")
    assert err.getvalue().splitlines() == ["prestream 1", "arm", "arm 3"]


def test_status_line_on_a_terminal_keeps_one_line_per_phase(monkeypatch):
    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    err = Tty()
    monkeypatch.setattr(cli.sys, "stderr", err)
    s = cli._StatusLine(quiet=False)
    s("a", keep=True)
    s("a2")
    s("b", keep=True)
    s.note("output rates: because")
    assert err.getvalue() == "\ra\ra2\n\rb\nsmc-offboard: output rates: because\n"


# ---------------------------------------------------------------------- output auto-pick
def test_firmware_version_decodes_px4s_encoding():
    v = FirmwareVersion.decode((1 << 24) | (15 << 16) | (2 << 8) | 192)
    assert v == FirmwareVersion(1, 15, 2, 192) and str(v) == "1.15.2 rc"
    assert str(FirmwareVersion(1, 13, 3)) == "1.13.3"
    assert FirmwareVersion.decode(FirmwareVersion(1, 14, 0).encode()) == FirmwareVersion(1, 14, 0)
    assert FirmwareVersion.decode(0) is None


@pytest.mark.parametrize("autopilot, version, mode, says", [
    (fm.MAV_AUTOPILOT_PX4, FirmwareVersion(1, 13, 3), "actuator", "PX4 1.13.3 takes"),
    (fm.MAV_AUTOPILOT_PX4, FirmwareVersion(1, 12, 0), "actuator", "PX4 <= 1.13"),
    (fm.MAV_AUTOPILOT_PX4, FirmwareVersion(1, 14, 0), "rates", "removed in 1.14"),
    (fm.MAV_AUTOPILOT_PX4, FirmwareVersion(1, 15, 0), "rates", "PX4 1.15.0 has no"),
    (fm.MAV_AUTOPILOT_PX4, None, "rates", "did not report its version within 2 s"),
    (fm.MAV_AUTOPILOT_ARDUPILOTMEGA, None, "rates", "ArduPilot takes SET_ATTITUDE_TARGET"),
    (fm.MAV_AUTOPILOT_ARDUPILOTMEGA, FirmwareVersion(4, 5, 0), "rates", "ArduPilot"),
])
def test_output_choice(autopilot, version, mode, says):
    choice = choose_output(autopilot, version, 2.0)
    assert choice.mode == mode and says in choice.reason


def test_explicit_actuator_refused_where_it_cannot_fly():
    assert "removed in 1.14" in actuator_refusal(fm.MAV_AUTOPILOT_PX4, FirmwareVersion(1, 15, 0))
    assert "ArduPilot" in actuator_refusal(fm.MAV_AUTOPILOT_ARDUPILOTMEGA, None)
    assert actuator_refusal(fm.MAV_AUTOPILOT_PX4, FirmwareVersion(1, 13, 3)) is None
    assert actuator_refusal(fm.MAV_AUTOPILOT_PX4, None) is None  # unknown: let it try


def test_the_sitl_child_is_given_the_plant_rate_checked_before(monkeypatch):
    started: list[list[str]] = []
    monkeypatch.setattr(cli.subprocess, "Popen", lambda cmd, **kw: started.append(cmd))
    args = cli.build_parser().parse_args(["--sitl", "--rate", "100"])
    cli._start_sitl(args, 14999, 500.0)
    assert started[0][started[0].index("--lockstep-steps") + 1] == "5"


@pytest.mark.parametrize("flags, flown", [
    (["--vehicle", "holdout-30"], "holdout-30"),
    (["--vehicle", "holdout-30", "--sitl-vehicle", "ardupilot-quad"], "ardupilot-quad"),
])
def test_the_sitl_flies_sitl_vehicle_else_vehicle(monkeypatch, flags, flown):
    """GIVEN --sitl-vehicle (an identified file flown on the vehicle it came from) THEN the SITL
    child is given that vehicle, else --vehicle's."""
    started: list[list[str]] = []
    monkeypatch.setattr(cli.subprocess, "Popen", lambda cmd, **kw: started.append(cmd))
    cli._start_sitl(cli.build_parser().parse_args(["--sitl", *flags]), 14999, 500.0)
    cmd = started[0]
    assert cmd.count("--vehicle") == 1 and cmd[cmd.index("--vehicle") + 1] == flown


@pytest.mark.parametrize("flags, words", [
    (["--connect", "udpin:127.0.0.1:0", "--sitl-vehicle", "ardupilot-quad"], "needs --sitl"),
    (["--sitl", "--sitl-vehicle", "no-such-quad"], "no-such-quad"),
])
def test_a_wrong_sitl_vehicle_is_one_line_and_exit_2(tmp_path, capsys, flags, words):
    rc = cli.main([*flags, "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and words in err[0], err



#: ``<repo>/../shared/data/logs``: real autopilots' logs (a copy of shared/ beside the clone).
SHARED_LOGS = Path(__file__).resolve().parents[3] / "shared" / "data" / "logs"


@pytest.mark.parametrize("log, autopilot, version, mode", [
    ("px4-hexa-real-posctl-2022-06-02.tlog", fm.MAV_AUTOPILOT_PX4, "1.11.3", "actuator"),
    ("ardupilot-quad-sitl-guided-setpoints-2024-11-05.tlog", fm.MAV_AUTOPILOT_ARDUPILOTMEGA,
     "4.2.3", "rates"),
])
def test_real_autopilots_version_messages_decode(log, autopilot, version, mode):
    """GIVEN the AUTOPILOT_VERSION a real PX4 (1.11.3) and ArduCopter (4.2.3) sent, read by
    pymavlink from their tlogs THEN the decoding and the choice agree with the version."""
    from pymavlink import mavutil

    path = SHARED_LOGS / log
    if not path.is_file():
        pytest.skip(f"{path} not present")
    conn = mavutil.mavlink_connection(str(path))
    msg = conn.recv_match(type="AUTOPILOT_VERSION")
    assert msg is not None
    v = FirmwareVersion.decode(msg.flight_sw_version)
    assert str(v) == version
    assert choose_output(autopilot, v, 2.0).mode == mode
