"""Issue 24 item 2, "a vehicle file that is 30 % wrong", on the actuator output (PX4 1.13): the
SITL flies the true vehicle (``px4-sihsim-quadx``), the offboard a file 30 % wrong in what the
pre-flight check cannot see (a 30 % mass error changes the hover throttle and is refused
before arming: test_preflight_checks).

Measured over s1 and s3 (3 s from their start, 250 Hz, lockstep), each error alone: inertia
x0.7 / x1.3, arm length x0.7 / x1.3, thrust coefficient x0.7 / x1.3 with the mass scaled to
keep the hover throttle, motor time constant x1.3, drag coefficient x0.7. None breaches the
shipped envelope: sosmc_hw's switching term absorbs a torque authority 23 % low or 43 % high.
The worst, the arm 30 % long (the law believes each throttle gives 30 % more torque than it
does), on s3 (d4 = 2.5 sin 3t): max tilt 13.0 deg, body rate 277 deg/s, tracking error
0.086 m, against 12.0 deg, 258 deg/s, 0.075 m with the true file; limits 60 deg, 600 deg/s,
1.5 m. So the test is that this flight stays inside the envelope and the check lets it fly.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import yaml

os.environ.setdefault("MAVLINK20", "1")
from offboard_helpers import short_scenario  # noqa: E402

from smc_offboard.cli.offboard import main  # noqa: E402
from smc_offboard.core import params  # noqa: E402

PLANT_HZ, RATE_HZ = 1000, 250.0  # params/sitl.yaml SIM_RATE; the control rate
TRUE = "px4-sihsim-quadx"
ENV = params.load_envelope()


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _wrong_file(tmp_path: Path, key: str, factor: float) -> Path:
    """The true vehicle file with ``key`` times ``factor``."""
    data = yaml.safe_load((params.PARAMS_DIR / "vehicles" / f"{TRUE}.yaml").read_text())
    data[key] = data[key] * factor
    path = tmp_path / f"{TRUE}-{key}-x{factor:g}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _fly(tmp_path: Path, capsys, vehicle_file: Path, scenario: Path) -> tuple[int, str, Path]:
    """PX4 1.13's SITL flying the true vehicle in lockstep from the scenario's start; the
    offboard (sosmc_hw, actuator output) with ``vehicle_file``. Exit code, stderr, out dir."""
    port = _free_udp_port()
    sitl = subprocess.Popen(
        [sys.executable, "-m", "smc_sitl.cli", "--px4-version", "1.13", "--vehicle", TRUE,
         "--lockstep", "--lockstep-steps", str(round(PLANT_HZ / RATE_HZ)), "--scenario",
         str(scenario), "--spawn", "scenario", "--gcs-port", "0", "--api-port", "0",
         "--api-remote", f"127.0.0.1:{port}", "--quiet"], stdin=subprocess.DEVNULL)
    out = tmp_path / "out"
    try:
        rc = main(["--connect", f"udpin:127.0.0.1:{port}", "--lockstep", "--vehicle",
                   str(vehicle_file), "--output", "actuator", "--scenario", str(scenario),
                   "--rate", f"{RATE_HZ:g}", "--no-land", "--json", "--no-figures",
                   "--out", str(out)])
    finally:
        sitl.terminate()
        sitl.wait(10)
    return rc, capsys.readouterr().err, out


def test_an_arm_30_percent_long_passes_the_check_and_flies_s3_inside_the_envelope(
        tmp_path, capsys):
    """GIVEN the offboard's vehicle file with the arm 30 % long (hover throttle unchanged:
    the pre-flight check passes it) WHEN s3 is flown for 3 s on the actuator output THEN it
    completes with no envelope breach, its tilt, body rate and tracking error well inside the
    shipped limits (measured: 13.0 deg, 277 deg/s, 0.086 m)."""
    wrong = _wrong_file(tmp_path, "arm_length_m", 1.3)
    rc, err, out = _fly(tmp_path, capsys, wrong, short_scenario(tmp_path, "s3", 3.0))
    assert rc == 0, err
    assert f"check ok: vehicle file {wrong}" in err  # the hover check cannot see the arm
    m = json.loads((out / "metrics.json").read_text())
    assert m["output"] == "actuator" and m["vehicle"] == str(wrong)
    assert m["completed"] and m["envelope_breach"] is None
    h = np.load(out / "history.npz")
    tilt = np.degrees(np.arccos(np.clip(np.cos(h["phi"]) * np.cos(h["theta"]), -1.0, 1.0)))
    rate = np.degrees(np.sqrt(h["p"] ** 2 + h["q"] ** 2 + h["r"] ** 2))
    err_m = np.sqrt((h["x"] - h["x_ref"]) ** 2 + (h["y"] - h["y_ref"]) ** 2
                    + (h["z"] - h["z_ref"]) ** 2)
    assert float(tilt.max()) < 0.5 * ENV.max_tilt_deg, float(tilt.max())
    assert float(rate.max()) < 0.6 * ENV.max_body_rate_deg_s, float(rate.max())
    assert float(err_m.max()) < 0.1 * ENV.max_tracking_error_m, float(err_m.max())
    # the flight is s3's: the law still tracks under d4 (the true file's RMSE are 0.028 /
    # 0.036 / 0.008 m)
    assert max(m["rmse"][k] for k in ("x", "y", "z")) < 0.06, m["rmse"]
