"""``smc-offboard --connect /dev/pts/N,BAUD`` against ``smc-sitl --serial pty,BAUD`` (issue 24
item 5): a lockstep flight through a pseudo-terminal pair whose other end is the SITL, its wire
modelled at the baud rate; the pre-flight link budget refusing a control rate the link cannot
carry and naming one it can."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import pytest

os.environ.setdefault("MAVLINK20", "1")
from offboard_helpers import short_scenario  # noqa: E402

from smc_offboard.cli.offboard import main  # noqa: E402
from smc_offboard.wire import link  # noqa: E402

PLANT_HZ = 1000  # params/sitl.yaml SIM_RATE


@pytest.fixture
def serial_sitl(lockstep_params: Path) -> Iterator[Callable[..., str]]:
    """``start(baud, scenario, rate, personality, spawn)``: ``smc-sitl --serial pty,BAUD`` in
    lockstep, spawned at the scenario's initial state (or on the ground); the pseudo-terminal
    path a client opens."""
    children: list[subprocess.Popen[bytes]] = []

    def start(baud: int, scenario: Path, rate: float, personality: Sequence[str] = (),
              spawn: str = "scenario") -> str:
        proc = subprocess.Popen(
            [sys.executable, "-m", "smc_sitl.cli", "--params", str(lockstep_params),
             "--serial", f"pty,{baud}", "--lockstep", "--lockstep-steps",
             str(round(PLANT_HZ / rate)), "--scenario", str(scenario), "--spawn", spawn,
             *personality, "--gcs-port", "0", "--api-port", "0", "--api-remote",
             "127.0.0.1:9", "--quiet"],
            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE)
        children.append(proc)
        assert proc.stdout is not None
        line = proc.stdout.readline().decode().strip()
        assert line.startswith("serial:"), line
        return line[len("serial:"):]

    yield start
    for proc in children:
        proc.terminate()
        proc.wait(10)


def _offboard(capsys, lockstep_params: Path, out: Path, where: list[str], scenario: Path,
              rate: float) -> tuple[int, str, str]:
    """A flight of the default law (sosmc_hw); exit code, stdout, stderr."""
    rc = main([*where, "--scenario", str(scenario), "--rate", f"{rate:g}", "--no-land",
               "--json", "--no-figures", "--params", str(lockstep_params), "--out", str(out)])
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


def _metrics(out: str) -> dict:
    return json.loads(out.strip().splitlines()[-1])


def _sent_commands(tlog: Path) -> set[int]:
    return {m.command for _, m in link.LogStream(tlog)
            if m.get_type() == "COMMAND_LONG" and m.get_srcComponent() == link.OFFBOARD_COMPID}


def _autopilot_seq_gaps(tlog: Path) -> int:
    """Messages of the autopilot's (1, 1) missing from the log by their sequence numbers."""
    gaps, last = 0, None
    for _, m in link.LogStream(tlog):
        if m.get_type() == "BAD_DATA" or (m.get_srcSystem(), m.get_srcComponent()) != (1, 1):
            continue
        if last is not None:
            gaps += (m.get_seq() - last - 1) % 256
        last = m.get_seq()
    return gaps


#: (the SITL's flags, the vehicle last; spawned at the scenario's start): PX4 1.13 from its
#: start; PX4 1.15 with its SIH airframe from the ground (its estimator origin is not the
#: ground: a take-off anchors it)
PERSONALITIES = {"px4-1.13": ((), True),
                 "px4-1.15": (("--px4-version", "1.15", "--vehicle", "px4-sihsim-quadx"), False)}


@pytest.mark.parametrize("personality", sorted(PERSONALITIES))
def test_921600_baud_flies_and_scores_like_the_udp_flight(personality, capsys, tmp_path,
                                                          lockstep_params, serial_sitl):
    """GIVEN s1 cut to 2 s at 250 Hz, on PX4 1.13 (from its initial state) and PX4 1.15 (from
    the ground) WHEN flown through a pty at 921,600 baud (the budget check passes: 39 kB/s of
    the 46 kB/s planned) THEN it completes with no message lost, and its RMSE are the UDP
    lockstep flight's."""
    flags, airborne = PERSONALITIES[personality]
    spawn = "scenario" if airborne else "ground"
    start = ["--no-takeoff"] if airborne else []
    sc = short_scenario(tmp_path, "s1", 2.0)
    path = serial_sitl(921600, sc, 250.0, flags, spawn)
    rc, out, err = _offboard(capsys, lockstep_params, tmp_path / "serial",
                             ["--connect", f"{path},921600", "--lockstep", *start,
                              *flags[-2:]],  # the vehicle (the autopilot says what it is)
                             sc, 250.0)
    assert rc == 0, err
    assert f"check ok: link budget: {path} at 921600 baud carries 92160 B/s" in err
    serial = _metrics(out)
    rc, out, err = _offboard(capsys, lockstep_params, tmp_path / "udp",
                             ["--sitl", "--spawn", spawn, *start, *flags], sc, 250.0)
    assert rc == 0, err
    assert "link budget" not in err  # a network link: nothing to check
    udp = _metrics(out)
    assert serial["completed"]
    # every message crossed the link (metrics.json's messages_lost also counts the messages
    # that came with the first HEARTBEAT, which the session reads past)
    assert _autopilot_seq_gaps(tmp_path / "serial" / "flight.tlog") == 0
    # within 1 %: the serial link's default streams are scaled down to fit it, so the
    # ATTITUDE_QUATERNION samples the tracker also takes come at other steps than over UDP
    for k in ("x", "y", "z", "psi"):
        assert serial["rmse"][k] == pytest.approx(udp["rmse"][k], rel=0.01, abs=1e-6), k


def test_57600_baud_refuses_250_hz_before_arming_and_flies_the_rate_it_names(
        capsys, tmp_path, lockstep_params, serial_sitl):
    """GIVEN a pty at 57,600 baud (5,760 B/s each way) and the rates output WHEN asked for
    250 Hz THEN exit 1 before anything is armed, one line with the need (12,771 B/s up,
    39,091 B/s down), the link and the rate that fits (17 Hz: by hand in test_link_budget);
    at that rate s1 flies with no message lost on the link."""
    sc = short_scenario(tmp_path, "s1", 2.0)
    path = serial_sitl(57600, sc, 250.0)
    where = ["--connect", f"{path},57600", "--lockstep", "--no-takeoff", "--output", "rates"]
    out_dir = tmp_path / "refused"
    rc, _, err = _offboard(capsys, lockstep_params, out_dir, where, sc, 250.0)
    assert rc == 1, err
    line = [x for x in err.splitlines() if "link budget" in x and "REFUSED" in x]
    assert len(line) == 1, err
    assert (f"{path} at 57600 baud carries 5760 B/s each way" in line[0]
            and "needs 12771 B/s up (SET_ATTITUDE_TARGET)" in line[0]
            and "39091 B/s down" in line[0]
            and line[0].endswith("does not fit, --rate 17 or lower fits")), line[0]
    assert "pre-flight check refused: link budget" in err
    assert link.MAV_CMD_COMPONENT_ARM_DISARM not in _sent_commands(out_dir / "flight.tlog")
    where[1] = f"{serial_sitl(57600, sc, 17.0)},57600"
    rc, out, err = _offboard(capsys, lockstep_params, tmp_path / "fits", where, sc, 17.0)
    assert rc == 0, err
    assert "check ok: link budget" in err
    flown = _metrics(out)
    assert flown["completed"] and flown["control_rate_hz"] == 17.0
    # the bounds of the rates output at 50 Hz over UDP (test_offboard_loopback)
    assert flown["rmse"]["x"] < 0.1 and flown["rmse"]["y"] < 0.1 and flown["rmse"]["z"] < 0.6
    assert _autopilot_seq_gaps(tmp_path / "fits" / "flight.tlog") == 0
