"""Issue 24 item 1: the pre-flight checks before arming, and ``smc-offboard --check``.

The verdicts on numbers (no I/O), then each check against the built-in SITL in real time: all
pass on the default SITLs (PX4 1.13 and 1.15, ArduCopter); a vehicle file 30 % off the
autopilot's hover throttle, a telemetry stream too slow for the control rate (a SITL whose
plant runs at 100 Hz) and a slow link (a relay delaying every datagram 20 ms) are refused,
exit 1, nothing armed.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import pytest
import yaml
from offboard_helpers import fast_ekf, main
from realtime_sitl import (
    DelayRelay,
    ardupilot_sitl,
    free_tcp_port,
    free_udp_port,
    px4_sitl,
    tlog_commands,
)

from smc_offboard.core import params
from smc_offboard.offboard.calibration import Limits
from smc_offboard.offboard.preflight_checks import (
    loss_words,
    rate_verdicts,
    round_trip_verdict,
    vehicle_verdicts,
)
from smc_offboard.wire import flight_modes as fm

PX4, ARDUPILOT = fm.MAV_AUTOPILOT_PX4, fm.MAV_AUTOPILOT_ARDUPILOTMEGA
ARM = 400


def _vehicle(mass_factor: float = 1.0) -> params.VehicleParams:
    v = params.load_vehicle()
    return params.VehicleParams(**{**v.__dict__, "mass_kg": v.mass_kg * mass_factor})


def test_what_the_autopilot_does_if_the_offboard_dies_is_said_from_its_parameters():
    """GIVEN each autopilot's loss parameters WHEN put in words THEN the timeout and the action
    are named with their parameters."""
    old = loss_words(PX4, {"COM_OF_LOSS_T": 1.0, "COM_OBL_ACT": 1.0}).text
    assert "COM_OF_LOSS_T = 1 s" in old and "holds (AUTO.LOITER) (COM_OBL_ACT = 1)" in old
    new = loss_words(PX4, {"COM_OF_LOSS_T": 0.5, "COM_OBL_RC_ACT": 4.0}).text
    assert "COM_OF_LOSS_T = 0.5 s" in new and "lands (COM_OBL_RC_ACT = 4)" in new
    ap = loss_words(ARDUPILOT, {"GUID_TIMEOUT": 3.0, "FS_GCS_ENABLE": 5.0,
                                "FS_GCS_TIMEOUT": 5.0}).text
    assert "GUID_TIMEOUT = 3 s" in ap and "FS_GCS_ENABLE = 5: land after 5 s" in ap
    assert "not reported" in loss_words(ARDUPILOT, {}).text
    assert not any(v.refused for v in (loss_words(PX4, {}), loss_words(ARDUPILOT, {})))


def test_a_vehicle_file_30_percent_off_the_hover_throttle_is_refused_naming_both():
    """GIVEN the Pelican (hover 0.263) WHEN the autopilot's hover throttle is 0.263 / 0.80 or
    1.3 times the file's THEN refused (both numbers and the file named); within 20 %: passes;
    a tilt limit beyond what the file's thrust holds is refused too."""
    own = 1.32 * 9.81 / _vehicle().max_thrust_n
    for hover, refused in ((own, False), (own * 1.19, False), (own * 1.3, True),
                           (own / 1.3, True)):
        limits = Limits(hover_throttle=hover, sources={"hover": "MPC_THR_HOVER"})
        v = vehicle_verdicts(_vehicle(), "params/vehicle.yaml", limits)[0]
        assert v.refused is refused, v.text
        assert f"{own:.3f}" in v.text and f"{hover:.3f}" in v.text
        assert "params/vehicle.yaml" in v.text and "MPC_THR_HOVER" in v.text
    heavy = _vehicle(3.0)  # hover 0.79: its thrust holds the altitude up to 37.9 deg of tilt
    for tilt_deg, refused in ((45.0, False), (60.0, True)):
        tilt = Limits(tilt_max_rad=math.radians(tilt_deg), sources={"tilt": "MPC_TILTMAX_AIR"})
        v = vehicle_verdicts(heavy, "f.yaml", tilt)[1]
        assert v.refused is refused and "37.9 deg" in v.text, v.text


def test_rates_and_round_trip_bounds():
    """GIVEN measured figures WHEN judged for a 250 Hz loop THEN a slow stream is refused with
    its rate and how to raise it on that autopilot; the round trip bound depends on the
    output (actuator tighter than rates); no answer is said, not refused."""
    ok = rate_verdicts(PX4, 250.0, ("ATTITUDE", 250.0), 125.0, "2.0 s")
    assert not any(v.refused for v in ok)
    slow = rate_verdicts(PX4, 250.0, ("ATTITUDE", 100.0), 100.0, "2.0 s")
    assert slow[0].refused and "100 Hz" in slow[0].text and "mavlink stream" in slow[0].text
    assert not slow[1].refused
    ap = rate_verdicts(ARDUPILOT, 250.0, ("ATTITUDE", 250.0), 50.0, "2.0 s")[1]
    assert ap.refused and "SRx_POSITION" in ap.text
    assert round_trip_verdict("rates", (0.008, 0.02), 100).refused is False
    assert round_trip_verdict("actuator", (0.008, 0.02), 100).refused is True
    assert "p99 20.00 ms" in round_trip_verdict("actuator", (0.008, 0.02), 100).text
    assert not round_trip_verdict("actuator", None, 100).refused


def _check(tmp_path: Path, url: str, *args: str) -> int:
    return main(["--connect", url, "--check", "--quiet", "--out", str(tmp_path), *args])


@pytest.mark.alone  # the round trip's real-time bound: see conftest
@pytest.mark.loopback
@pytest.mark.parametrize("version", ["1.13", "1.15"])
def test_check_passes_on_the_default_px4_sitl(tmp_path, capsys, version):
    """GIVEN a default SITL (real time) WHEN ``--check`` THEN exit 0, one line per check with
    the figures, nothing armed, and a previous flight's files in --out are kept."""
    (tmp_path / "metrics.json").write_text("{}")
    port = free_udp_port()
    with px4_sitl(port, "--px4-version", version):
        rc = _check(tmp_path, f"udpin:127.0.0.1:{port}")
    err = capsys.readouterr().err
    assert rc == 0, err
    for text in ("check ok: if smc-offboard dies: PX4 leaves OFFBOARD COM_OF_LOSS_T = 1 s",
                 "check ok: telemetry ATTITUDE", "check ok: telemetry LOCAL_POSITION_NED",
                 "check ok: round trip (TIMESYNC): p50", "MPC_THR_HOVER = 0.263: +0%",
                 "pre-flight checks passed; nothing armed (--check)"):
        assert text in err
    assert ("COM_OBL_RC_ACT" if version == "1.15" else "COM_OBL_ACT") in err
    assert (tmp_path / "metrics.json").exists() and (tmp_path / "check.tlog").exists()
    assert ARM not in tlog_commands(tmp_path / "check.tlog")


@pytest.mark.alone  # the round trip's real-time bound: see conftest
@pytest.mark.loopback
def test_check_passes_on_the_default_arducopter_sitl(tmp_path, capsys):
    """GIVEN ArduCopter (real time, EKF origin after 1 s) WHEN ``--check`` with its vehicle
    (and --set-guid-options, as it would fly) THEN exit 0; GUID_TIMEOUT is said."""
    port = free_tcp_port()
    d = fast_ekf(tmp_path, params.PARAMS_DIR)
    with ardupilot_sitl(port, "--vehicle", "ardupilot-quad", "--params", str(d)):
        rc = _check(tmp_path / "out", f"tcp:127.0.0.1:{port}", "--vehicle", "ardupilot-quad",
                    "--set-guid-options")
    err = capsys.readouterr().err
    assert rc == 0, err
    assert "ArduCopter stays in GUIDED; GUID_TIMEOUT = 3 s" in err
    assert "check ok: round trip (TIMESYNC)" in err and "REFUSED" not in err


@pytest.mark.alone  # the round trip's real-time bound: see conftest
@pytest.mark.loopback
def test_a_vehicle_file_30_percent_heavy_is_refused_before_arming(tmp_path, capsys):
    """GIVEN the default SITL (the Pelican) WHEN flown (no --check) with a vehicle file 30 %
    heavier THEN the hover check refuses, naming both numbers and the file; exit 1, no arming
    asked."""
    data = yaml.safe_load((params.PARAMS_DIR / "vehicle.yaml").read_text())
    data["mass_kg"] = data["mass_kg"] * 1.3
    heavy = tmp_path / "heavy.yaml"
    heavy.write_text(yaml.safe_dump(data))
    port = free_udp_port()
    with px4_sitl(port):
        rc = main(["--connect", f"udpin:127.0.0.1:{port}", "--quiet", "--no-figures",
                   "--vehicle", str(heavy), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 1, err
    line = next(ln for ln in err.splitlines() if "REFUSED" in ln)
    assert str(heavy) in line and "0.342" in line and "MPC_THR_HOVER = 0.263" in line
    assert "+30%" in line and "pre-flight check refused" in err
    assert ARM not in tlog_commands(tmp_path / "out" / "flight.tlog")


@pytest.mark.alone  # the round trip's real-time bound: see conftest
@pytest.mark.loopback
def test_a_telemetry_stream_too_slow_for_the_control_rate_is_refused(tmp_path, capsys):
    """GIVEN a SITL whose plant (and so its streams) runs at 100 Hz WHEN checked for a 250 Hz
    loop THEN ATTITUDE's rate is refused with the figure and PX4's ``mavlink stream``."""
    d = tmp_path / "params"
    shutil.copytree(params.PARAMS_DIR, d)
    sitl_yaml = d / "sitl.yaml"
    data = yaml.safe_load(sitl_yaml.read_text())
    data["rates"]["plant_rate_hz"] = 100
    sitl_yaml.write_text(yaml.safe_dump(data))
    port = free_udp_port()
    with px4_sitl(port, "--params", str(d)):
        rc = _check(tmp_path, f"udpin:127.0.0.1:{port}")
    err = capsys.readouterr().err
    assert rc == 1, err
    line = next(ln for ln in err.splitlines() if "REFUSED: telemetry ATTITUDE" in ln)
    seen = float(line.split("ATTITUDE: ")[1].split(" Hz")[0])
    assert 80 <= seen <= 120 and "needs >= 200 Hz" in line and "mavlink stream" in line


@pytest.mark.loopback
def test_a_slow_link_is_refused_for_actuator_output(tmp_path, capsys):
    """GIVEN 20 ms added each way between the offboard and the SITL (PX4 1.13: the actuator
    output) WHEN checked THEN the TIMESYNC round trip (>= 40 ms) is refused, figure printed."""
    port = free_udp_port()
    relay = DelayRelay(port, 0.020)
    relay.start()
    try:
        with px4_sitl(relay.port):
            rc = _check(tmp_path, f"udpin:127.0.0.1:{port}")
    finally:
        relay.stop = True
        relay.join(5)
    err = capsys.readouterr().err
    assert rc == 1, err
    line = next(ln for ln in err.splitlines() if "REFUSED: round trip (TIMESYNC)" in ln)
    p50 = float(line.split("p50 ")[1].split(" ms")[0])
    assert p50 >= 40.0 and "the actuator output takes p50 <= 5 ms, p99 <= 15 ms" in line
