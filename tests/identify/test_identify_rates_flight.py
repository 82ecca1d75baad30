"""An ``--identify --output rates`` flight of the built-in SITL (PX4 1.13, which streams
ACTUATOR_CONTROL_TARGET, the rate loop's output), then ``smc-log identify`` on its tlog: the
vehicle file's hover fraction, thrust and torque effectiveness within 5 %, its motor time
constant within 20 %, from the file's own numbers (issue 25 item 1). The Pelican's motors are
ideal (time constant 0), so the holdout vehicle (30 ms) is flown too: its lag is found from the
commanded torques, not from the lagged rotor outputs."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import yaml

os.environ.setdefault("MAVLINK20", "1")
from identify_helpers import HOLDOUT, file_ratios, fly  # noqa: E402
from pymavlink import mavutil  # noqa: E402

from smc_offboard.cli.log import main as log_main  # noqa: E402

RATIOS = ("hover_fraction", "thrust_eff", "torque_eff_x", "torque_eff_y", "torque_eff_z")
#: A motor time constant of 0: 20 % of 0 is 0; the lag found must stay within this (as
#: test_identify_flights.py: a bit over one 4 ms control period).
TAU_ZERO_S = 0.005


def _group0(tlog: Path) -> list[list[float]]:
    m = mavutil.mavlink_connection(str(tlog))
    out = []
    while (msg := m.recv_match(type="ACTUATOR_CONTROL_TARGET")) is not None:
        assert msg.group_mlx == 0
        out.append(list(msg.controls))
    return out


@pytest.mark.parametrize("vehicle_name", ["pelican", "holdout-30"])
def test_a_rates_identification_flight_recovers_the_vehicle(
        tmp_path: Path, lockstep_params: Path, capsys: pytest.CaptureFixture[str],
        vehicle_name: str) -> None:
    """GIVEN the Pelican (params/vehicle.yaml) or the holdout vehicle flown by
    ``smc-offboard --identify --output rates`` on the PX4 1.13 SITL THEN its tlog holds
    ACTUATOR_CONTROL_TARGET group 0 (torques in -1..1, throttle 0..1, the last four 0) and
    ``smc-log identify`` takes its torques from it and recovers the file's ratios within 5 %
    and the motor lag within 20 %."""
    vehicle = lockstep_params / "vehicle.yaml" if vehicle_name == "pelican" else HOLDOUT
    tlog = fly(tmp_path, vehicle, lockstep_params, output="rates")
    controls = _group0(tlog)
    assert len(controls) > 1000
    want = file_ratios(vehicle)
    airborne = [c for c in controls if c[3] > 0.5 * want["hover_fraction"]]
    assert len(airborne) > 500
    assert all(-1.0 <= c[i] <= 1.0 for c in controls for i in range(3))
    assert all(0.0 <= c[3] <= 1.0 and c[4:] == [0.0] * 4 for c in controls)
    assert max(abs(c[0]) for c in airborne) > 0.01  # the doublets reach the torques
    mass = yaml.safe_load(vehicle.read_text())["mass_kg"]
    out = tmp_path / "id"
    rc = log_main(["identify", str(tlog), "--mass-kg", str(mass), "--out", str(out)])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    assert "ACTUATOR_CONTROL_TARGET" in (out / "identification.md").read_text()
    got = file_ratios(out / "vehicle.yaml")
    for k in RATIOS:
        assert got[k] == pytest.approx(want[k], rel=0.05), k
    if want["tau"] > 0:
        assert got["tau"] == pytest.approx(want["tau"], rel=0.2)
    else:
        assert got["tau"] <= TAU_ZERO_S
