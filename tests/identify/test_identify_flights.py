"""Identification flights of the built-in SITL (items 1 and 2 of issue 25): the excitation on
sosmc_hw flown through the offboard, then ``smc-log identify`` on its tlog recovers the vehicle
file's hover fraction, thrust and torque effectiveness within 5 % and its motor time constant
within 20 % (twice that under px4-ekf), from the written vehicle.yaml's own numbers, and the
conditions' estimate noise and lag from the tlog's ground truth."""

from __future__ import annotations

import os
import struct
from pathlib import Path

import pytest
import yaml

os.environ.setdefault("MAVLINK20", "1")
from identify_helpers import HOLDOUT, file_ratios, fly  # noqa: E402
from pymavlink import mavutil  # noqa: E402

from smc_offboard.cli.log import main as log_main  # noqa: E402
from smc_offboard.conditions.schema import load_conditions  # noqa: E402
from smc_offboard.core import params  # noqa: E402

RATIOS = ("hover_fraction", "thrust_eff", "torque_eff_x", "torque_eff_y", "torque_eff_z")
#: A vehicle whose motors are ideal (time constant 0): 20 % of 0 is 0; the lag found must stay
#: within this (a bit over one 4 ms control period; the command reaches the plant a step later).
TAU_ZERO_S = 0.005


@pytest.fixture(scope="module")
def holdout_tlog(tmp_path_factory: pytest.TempPathFactory, lockstep_params: Path) -> Path:
    return fly(tmp_path_factory.mktemp("holdout"), HOLDOUT, lockstep_params)


@pytest.fixture(scope="module")
def ekf_tlog(tmp_path_factory: pytest.TempPathFactory, lockstep_params: Path) -> Path:
    return fly(tmp_path_factory.mktemp("ekf"), HOLDOUT, lockstep_params, conditions="px4-ekf")


def _identify(tlog: Path, out: Path, mass: float, capsys: pytest.CaptureFixture[str]) -> str:
    rc = log_main(["identify", str(tlog), "--mass-kg", str(mass), "--out", str(out)])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    return captured.out


def _check(written: Path, truth: Path, factor: float) -> None:
    got, want = file_ratios(written), file_ratios(truth)
    for k in RATIOS:
        assert got[k] == pytest.approx(want[k], rel=0.05 * factor), k
    if want["tau"] > 0:
        assert got["tau"] == pytest.approx(want["tau"], rel=0.2 * factor)
    else:
        assert got["tau"] <= TAU_ZERO_S * factor


def test_the_holdout_vehicle_is_recovered_from_its_identification_flight(
        holdout_tlog: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """GIVEN an identification flight of a vehicle 30 % off the Pelican everywhere (30 ms motor
    lag), identified on the Pelican's base file with the true mass THEN the written vehicle's
    ratios are the flown vehicle's, and the file says where each value came from."""
    mass = yaml.safe_load(HOLDOUT.read_text())["mass_kg"]
    out = tmp_path / "id"
    said = _identify(holdout_tlog, out, mass, capsys)
    assert said.startswith("identified: hover 0.5")
    _check(out / "vehicle.yaml", HOLDOUT, 1.0)
    text = (out / "vehicle.yaml").read_text()
    for key in ("thrust_coeff_n_s2", "ixx_kg_m2", "iyy_kg_m2", "drag_coeff_nm_s2",
                "motor_time_constant_s"):
        line = next(ln for ln in text.splitlines() if ln.startswith(key + ":"))
        assert "±" in line and "[t " in line, line
    assert "arm_length_m: 0.211  # from vehicle.yaml" in text  # not observable: the base's
    md = (out / "identification.md").read_text()
    assert "| torque_eff_x |" in md and "Not identified" in md  # drag in x, y: hover only
    assert {p.name for p in out.glob("fit_*.png")} == {
        "fit_rotation_x.png", "fit_rotation_y.png", "fit_rotation_z.png", "fit_thrust.png"}
    ideal = load_conditions(str(out / "conditions.yaml")).estimate  # the tlog's own truth
    assert max(ideal.rate_sigma_rad_s) < 1e-3 and ideal.lag_s == 0.0


def test_the_holdout_vehicle_under_px4_ekf_is_recovered_within_twice_the_tolerance(
        ekf_tlog: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """GIVEN the same vehicle flown under px4-ekf (estimate noise and bias, 5 ms lag, link
    latency and jitter: the law chatters, its torques swing +-0.5) THEN the ratios are within
    10 %, the motor lag within 40 % (the rotor-speed actuator model: a lag of each command as it
    is came out 8-15 % low there)."""
    out = _identify(ekf_tlog, tmp_path / "id", yaml.safe_load(HOLDOUT.read_text())["mass_kg"],
                    capsys)
    _check(tmp_path / "id" / "vehicle.yaml", HOLDOUT, 2.0)
    assert "rotor speeds lagged" in (tmp_path / "id" / "identification.md").read_text(), out
    got = load_conditions(str(tmp_path / "id" / "conditions.yaml")).estimate
    want = yaml.safe_load((params.PARAMS_DIR / "conditions" / "px4-ekf.yaml").read_text())[
        "estimate"]
    assert got.lag_s == pytest.approx(want["lag_s"], abs=0.001)
    for key in ("rate_sigma_rad_s", "vel_sigma_m_s"):
        assert getattr(got, key) == pytest.approx(want[key], rel=0.2), key


def _cut(tlog: Path, dest: Path, after_air_s: float) -> Path:
    """``tlog`` up to ``after_air_s`` of the vehicle's clock after it first was 0.4 m up."""
    m = mavutil.mavlink_connection(str(tlog))
    records, t_air = [], None
    while (msg := m.recv_match()) is not None:
        if msg.get_type() == "LOCAL_POSITION_NED" and msg.z < -0.4 and t_air is None:
            t_air = msg.time_boot_ms * 1e-3
        if (t_air is not None and msg.get_type() == "ATTITUDE"
                and msg.time_boot_ms * 1e-3 > t_air + after_air_s):
            break
        records.append(struct.pack(">Q", int(msg._timestamp * 1e6)) + msg.get_msgbuf())
    dest.write_bytes(b"".join(records))
    return dest


@pytest.mark.parametrize(("after_air_s", "says"), [
    (-1.0, "no flight"), (4.5, "nothing identified")])
def test_a_log_without_a_flight_or_too_short_says_what_is_missing(
        holdout_tlog: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str],
        after_air_s: float, says: str) -> None:
    """GIVEN the flight cut before the lift-off, or 4.5 s after it (under 3 s of usable flight
    per axis) THEN one line on stderr naming the file and what is missing, exit 2, no file."""
    log = _cut(holdout_tlog, tmp_path / "cut.tlog", after_air_s)
    rc = log_main(["identify", str(log), "--out", str(tmp_path / "id")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and "cut.tlog" in err[0] and says in err[0], err
    assert not (tmp_path / "id" / "vehicle.yaml").exists()


@pytest.mark.parametrize("mass", ["0", "-1.5"])
def test_a_mass_not_above_zero_is_refused(holdout_tlog: Path, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str], mass: str) -> None:
    rc = log_main(["identify", str(holdout_tlog), "--mass-kg", mass, "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "--mass-kg" in err[0] and "> 0" in err[0]
