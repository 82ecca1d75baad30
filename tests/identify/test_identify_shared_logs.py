"""``smc-log identify`` on the shared logs of the real autopilot SITLs, against the vehicle files
derived from their sources (../shared/data/logs/README.md sections 4-6), and on the pyulog sample
logs of real vehicles: what it finds, with its uncertainty, never a traceback."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from identify_helpers import SHARED_LOGS, file_ratios, shipped

from smc_offboard.cli.log import main as log_main

PX4_SIH_ULOGS = ("px4-v1.15-sih-sosmc_hw-attitude-s1.ulg",
                 "px4-v1.15-sih-sosmc_hw-rates-viviani.ulg")
ARDUCOPTER_BIN = "arducopter-sitl-smc-offboard-rates-s1.bin"
PYULOG_SAMPLES = ("px4-pyulog-sample.ulg", "px4-v1.11.2-multicopter-pyulog-sample-log-small.ulg",
                  "px4-auto-takeoff-loiter-rtl-pyulog-sample-events.ulg")


def _log(name: str) -> Path:
    path = SHARED_LOGS / name
    if not path.is_file():
        pytest.fail(f"shared log missing: {path} (a copy of shared/ beside the repository)")
    return path


@pytest.mark.parametrize("name", PX4_SIH_ULOGS)
def test_px4_sih_is_recovered_from_its_own_ulog(name: str, tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    """GIVEN real PX4 1.15 SIH's ULog of a sosmc_hw flight, attitude or rates output (no mass
    given: the log's SIH_MASS) THEN the vehicle written has px4-sihsim-quadx's hover fraction,
    thrust and torque effectiveness within 5 % and its SIH_T_TAU within 20 % (the SIH gyro's
    noise: instrumental variables on the rate setpoint); conditions from the SIH truth."""
    out = tmp_path / "id"
    rc = log_main(["identify", str(_log(name)), "--out", str(out)])  # the Pelican's base:
    # a value kept from the base (not identified) cannot pass for px4-sihsim-quadx's
    assert rc == 0, capsys.readouterr().err
    got, want = file_ratios(out / "vehicle.yaml"), file_ratios(shipped("px4-sihsim-quadx"))
    for k in ("hover_fraction", "thrust_eff", "torque_eff_x", "torque_eff_y", "torque_eff_z"):
        assert got[k] == pytest.approx(want[k], rel=0.05), k
    assert got["tau"] == pytest.approx(want["tau"], rel=0.2)
    assert "mass_kg: 1  # the log's SIH_MASS" in (out / "vehicle.yaml").read_text()
    assert "instrumental variables on the rate setpoint" in (
        out / "identification.md").read_text()
    est = yaml.safe_load((out / "conditions.yaml").read_text())["estimate"]
    assert 0.0 < est["att_sigma_rad"][0] < 0.05 and 0.0 <= est["lag_s"] < 0.05


def test_arducopter_is_recovered_from_its_dataflash_log(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """GIVEN real ArduCopter SITL's DataFlash log (RATE at 400 Hz) of the flight that lost
    attitude control (README section 4: the commanded collective 0 or 1 all flight) THEN the
    hover fraction and thrust effectiveness, from the collective the mixer applied (MOTB ThrOut
    through its compensation gain), and roll and pitch effectiveness are ardupilot-quad's within
    5 %; yaw, fitted where the mixer applied it, within 10 % (its SE is 16 %); the (instant)
    motors' lag, with INS_GYRO_FILTER's known lag in the model, under 2.5 ms and the delay one
    2.5 ms loop at most."""
    out = tmp_path / "id"
    rc = log_main(["identify", str(_log(ARDUCOPTER_BIN)), "--mass-kg", "3.0", "--out",
                   str(out)])
    assert rc == 0, capsys.readouterr().err
    got, want = file_ratios(out / "vehicle.yaml"), file_ratios(shipped("ardupilot-quad"))
    for k in ("hover_fraction", "thrust_eff", "torque_eff_x", "torque_eff_y"):
        assert got[k] == pytest.approx(want[k], rel=0.05), k
    assert got["torque_eff_z"] == pytest.approx(want["torque_eff_z"], rel=0.10)
    md = (out / "identification.md").read_text()
    assert "MOTB ThrOut x compensation gain" in md and "INS_GYRO_FILTER 20 Hz" in md
    assert "yaw where the mixer applied it" in md

    def row(name: str) -> float:  # the estimate itself (the base file's tau is 0 as well)
        line = next(x for x in md.splitlines() if x.startswith(f"| {name} |"))
        return float(line.split("|")[2].split("±")[0])

    assert row("tau") < 0.0025 and row("delay") <= 0.0026


@pytest.mark.parametrize("name", PYULOG_SAMPLES)
def test_the_pyulog_samples_of_real_vehicles_are_reported_without_a_traceback(
        name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """GIVEN real vehicles' ULogs (a bench log, a manual flight, an AUTO flight) THEN either one
    line saying what is missing (exit 2) or what was found with its standard errors (exit 0 /
    1, identification.md with a ± per estimate)."""
    out = tmp_path / "id"
    rc = log_main(["identify", str(_log(name)), "--out", str(out)])
    captured = capsys.readouterr()
    assert rc in (0, 1, 2)
    if rc == 2:
        assert len(captured.err.strip().splitlines()) == 1 and name in captured.err
    else:
        assert captured.out.startswith("identified: ")
        md = (out / "identification.md").read_text()
        assert md.count(" ± ") >= 4


@pytest.mark.parametrize("name", ("arducopter-sitl-sosmc_hw-attitude-s1.bin",
                                  "arducopter-sitl-sosmc_hw-rates-viviani.bin"))
def test_arducopters_hover_is_recovered_from_its_10_hz_logs(
        name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """GIVEN the sosmc_hw ArduCopter logs (RATE, ANG, MOTB and XKF1 core 0 at 10 Hz) THEN the
    hover fraction and thrust effectiveness are ardupilot-quad's within 5 % (the applied
    collective against XKF1's velocity); the rotation, its rates too slow to differentiate, is
    reported as not identified (exit 1, partial result, no traceback)."""
    out = tmp_path / "id"
    rc = log_main(["identify", str(_log(name)), "--mass-kg", "3.0", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(err) == 1 and "torque_eff_x" in err[0], err
    got, want = file_ratios(out / "vehicle.yaml"), file_ratios(shipped("ardupilot-quad"))
    for k in ("hover_fraction", "thrust_eff"):
        assert got[k] == pytest.approx(want[k], rel=0.05), k
    assert "torque_eff_x: body rates logged every 0.1 s" in (
        out / "identification.md").read_text()
