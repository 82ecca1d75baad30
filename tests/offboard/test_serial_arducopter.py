"""``smc-offboard --connect /dev/pts/N,BAUD --autopilot ardupilot`` against ``smc-sitl
--autopilot ardupilot --serial pty,BAUD`` (issue 24 item 5 on the ArduCopter personality): a
lockstep flight of the rates output through a pseudo-terminal pair whose other end is the
SITL, its wire modelled at the baud rate, scoring as the same flight over TCP; the pre-flight
link budget refusing 250 Hz at 57,600 baud before arming and naming a rate that fits."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

os.environ.setdefault("MAVLINK20", "1")
from offboard_helpers import short_scenario  # noqa: E402

from smc_offboard.cli.offboard import main  # noqa: E402
from smc_offboard.wire import link  # noqa: E402

PLANT_HZ = 1000  # params/sitl.yaml SIM_RATE
RATE_HZ = 250.0
#: ArduCopter takes SET_ATTITUDE_TARGET's thrust as thrust only with GUID_OPTIONS bit 3 (over
#: --connect the autopilot says what it is: --autopilot is for --sitl only).
LAW = ["--vehicle", "ardupilot-quad", "--output", "rates", "--set-guid-options"]


@pytest.fixture
def serial_arducopter(lockstep_params: Path) -> Iterator[Callable[[int, Path], str]]:
    """``start(baud, scenario)``: the ArduCopter personality in lockstep serving
    ``--serial pty,BAUD``, spawned at the scenario's initial state; the pty path to open."""
    children: list[subprocess.Popen[bytes]] = []

    def start(baud: int, scenario: Path) -> str:
        proc = subprocess.Popen(
            [sys.executable, "-m", "smc_sitl.cli", "--autopilot", "ardupilot", "--params",
             str(lockstep_params), "--serial", f"pty,{baud}", "--tcp", "0", "--lockstep",
             "--lockstep-steps", str(round(PLANT_HZ / RATE_HZ)), "--scenario", str(scenario),
             "--spawn", "scenario", "--vehicle", "ardupilot-quad", "--quiet"],
            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE)
        children.append(proc)
        assert proc.stdout is not None
        lines = [proc.stdout.readline().decode().strip() for _ in range(2)]
        assert lines[0].startswith("tcp:") and lines[1].startswith("serial:"), lines
        return lines[1][len("serial:"):]

    yield start
    for proc in children:
        proc.terminate()
        proc.wait(10)


def _offboard(capsys, lockstep_params: Path, out: Path, where: list[str],
              scenario: Path) -> tuple[int, str, str]:
    """A flight of the default law (sosmc_hw) at 250 Hz; exit code, stdout, stderr."""
    rc = main([*where, *LAW, "--scenario", str(scenario), "--rate", f"{RATE_HZ:g}",
               "--no-land", "--json", "--no-figures", "--params", str(lockstep_params),
               "--out", str(out)])
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


def _metrics(out: str) -> dict:
    return json.loads(out.strip().splitlines()[-1])


def _autopilot_seq_gaps(tlog: Path) -> tuple[int, int]:
    """Messages of the autopilot's (1, 1) missing from the log by their sequence numbers, and
    how many there are."""
    gaps, n, last = 0, 0, None
    for _, m in link.LogStream(tlog):
        if m.get_type() == "BAD_DATA" or (m.get_srcSystem(), m.get_srcComponent()) != (1, 1):
            continue
        if last is not None:
            gaps += (m.get_seq() - last - 1) % 256
        last, n = m.get_seq(), n + 1
    return gaps, n


def test_921600_baud_flies_arducopter_as_the_tcp_flight(capsys, tmp_path, lockstep_params,
                                                        serial_arducopter):
    """GIVEN s1 cut to 2 s from its initial state WHEN flown at 250 Hz through a pty at 921,600
    baud THEN it completes with no message of the autopilot lost and its RMSE within 3 % of
    the same flight over the SITL's TCP link."""
    sc = short_scenario(tmp_path, "s1", 2.0)
    path = serial_arducopter(921600, sc)
    rc, out, err = _offboard(capsys, lockstep_params, tmp_path / "serial",
                             ["--connect", f"{path},921600", "--lockstep", "--no-takeoff"], sc)
    assert rc == 0, err
    assert f"check ok: link budget: {path} at 921600 baud carries 92160 B/s" in err
    serial = _metrics(out)
    rc, out, err = _offboard(capsys, lockstep_params, tmp_path / "tcp",
                             ["--sitl", "--autopilot", "ardupilot", "--spawn", "scenario"], sc)
    assert rc == 0, err
    assert "link budget" not in err  # a network link: nothing to check
    tcp = _metrics(out)
    assert serial["completed"] and tcp["completed"]
    gaps, n = _autopilot_seq_gaps(tmp_path / "serial" / "flight.tlog")
    assert gaps == 0 and n > 2 * RATE_HZ * 2.0, (gaps, n)  # ATTITUDE + LOCAL_POSITION_NED
    # ArduCopter's arming retries go by the wall clock, so two flights of the same link differ
    # by where the flight starts: on a loaded machine (two busy loops beside the suite) x's
    # 3 mm moved by 0.9 mm. y (54 mm) and z (0.45 m) are held to 3 %, x to 2 mm, psi to 0.1 mrad.
    for k, floor in (("x", 2e-3), ("y", 1e-4), ("z", 1e-4), ("psi", 1e-4)):
        assert serial["rmse"][k] == pytest.approx(tcp["rmse"][k], rel=0.03, abs=floor), k


def test_57600_baud_refuses_250_hz_on_arducopter_before_arming(capsys, tmp_path,
                                                              lockstep_params,
                                                              serial_arducopter):
    """GIVEN a pty at 57,600 baud (5,760 B/s each way) WHEN asked for 250 Hz of the rates
    output THEN exit 1 before anything is armed, one line naming the link, the need and the
    rate that fits (17 Hz: by hand in test_link_budget)."""
    sc = short_scenario(tmp_path, "s1", 2.0)
    path = serial_arducopter(57600, sc)
    out_dir = tmp_path / "refused"
    rc, _, err = _offboard(capsys, lockstep_params, out_dir,
                           ["--connect", f"{path},57600", "--lockstep", "--no-takeoff"], sc)
    assert rc == 1, err
    line = [x for x in err.splitlines() if "link budget" in x and "REFUSED" in x]
    assert len(line) == 1, err
    assert (f"{path} at 57600 baud carries 5760 B/s each way" in line[0]
            and "needs 12771 B/s up (SET_ATTITUDE_TARGET)" in line[0]
            and line[0].endswith("does not fit, --rate 17 or lower fits")), line[0]
    assert "pre-flight check refused: link budget" in err
    sent = {m.command for _, m in link.LogStream(out_dir / "flight.tlog")
            if m.get_type() == "COMMAND_LONG"
            and m.get_srcComponent() == link.OFFBOARD_COMPID}
    assert link.MAV_CMD_COMPONENT_ARM_DISARM not in sent
