"""Issue 10's acceptance criterion "the shared log's flight, replayed, fails the old way and
flies the new way", on ``smc-sitl --autopilot ardupilot --vehicle ardupilot-quad``.

The flight (``../shared/data/logs/arducopter-sitl-smc-offboard-rates-s1``, its README): the
smc-offboard of 2026-12-15 against the real ArduCopter SITL, ``--output rates --controller
sosmc_hga --scenario s1 --params P`` with P's vehicle.yaml at mass 3.0 kg and Omega_max 1381 rad/s
(full-scale thrust 76 N), GUID_OPTIONS 8 on the autopilot, ``--heartbeat-timeout 90
--telemetry-timeout 90``; ArduCopter's DataFlash log shows it turning over.

* Old way: the SET_ATTITUDE_TARGETs that flight sent, at their logged times after its arming
  command, replayed into the personality (lockstep, the EKF timeline shortened: only the time
  after arming matters) must turn it over as the DataFlash log shows ArduCopter turning over.
* New way: today's smc-offboard, the user's parameters and vehicle file, default timeouts (the
  EKF's default 41.5 s timeline is waited for by the offboard itself; ``--lockstep`` only
  because this autopilot is a lockstep simulator), must fly s1: take off, track, land, disarm,
  exit 0.
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from ardupilot_replay import (
    GUIDED,
    LAND,
    Flown,
    Replay,
    read_commands,
    read_dataflash,
    shared_log,
    start_sitl,
    stop_sitl,
)
from pymavlink import mavutil

ARMED = mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED

#: What the replay must reproduce of the DataFlash log: the 2.5 s ArduCopter sat level on the
#: ground after arming with its motors stopped, ignoring the commands (ARMING_DELAY_SEC 2 s,
#: then MOT_SPOOL_TIME 0.5 s), the moments the tilt first went beyond 1.5 rad and beyond pi/2
#: (upside down), within 1 s of the log's (s after GUIDED), the share of the GUIDED window
#: spent beyond 1.5 rad (within a factor 2) and with a motor at its maximum (within 0.15).
LOST_WITHIN_S = 1.0
TILT_SHARE_FACTOR = 2.0
MOTOR_AT_MAX_WITHIN = 0.15
#: 2x the built-in SITL's s1 figures for the same controller and output (README, "What was
#: tried on what": built-in PX4 1.13, rates, 0.019 / 0.048 / 0.378 m), the project's "within 2x
#: of the built-in figures"; the old way was 2.40 / 2.25 / 2.34 m.
RMSE_BOUND_M = {"x": 0.038, "y": 0.096, "z": 0.756}


def _users_params(lockstep_params: Path, root: Path, **ekf: float) -> Path:
    """params/ as the user had it: vehicle.yaml at 3.0 kg and 1381 rad/s (the rest is the
    shipped vehicle file, not params/vehicles/ardupilot-quad.yaml), the autopilot with
    GUID_OPTIONS 8; ``ekf`` overrides the SITL's EKF timeline. Copied from the shipped files
    as the ``lockstep_params`` fixture has them (the SITL's lockstep poll off: not the user's
    configuration, the test machine's CPU)."""
    d = root / "params"
    shutil.copytree(lockstep_params, d)
    for name, edit in (("vehicle.yaml", {"mass_kg": 3.0, "omega_max_rad_s": 1381.0}),
                       ("ardupilot.yaml", None)):
        path = d / name
        data = yaml.safe_load(path.read_text())
        if edit is None:
            data["guided"]["options"] = 8
            data["ekf"].update(ekf)
        else:
            data.update(edit)
        path.write_text(yaml.safe_dump(data))
    return d


@pytest.fixture(scope="module")
def real() -> Flown:
    return read_dataflash(shared_log(".bin"))


@pytest.fixture(scope="module")
def replayed(tmp_path_factory: pytest.TempPathFactory, lockstep_params: Path) -> Flown:
    params = _users_params(lockstep_params, tmp_path_factory.mktemp("replay"), origin_s=1.0,
                           warmup_s=1.5)
    r = Replay(params, step_s=0.002)  # a target per attitude-controller update (SIM_CTRL_DEC)
    try:
        return r.fly(read_commands(shared_log(".tlog")))
    finally:
        r.close()


def test_the_dataflash_log_shows_arducopter_turning_over(real: Flown) -> None:
    """The reference, from ArduCopter's own log (ANG at 400 Hz, RCOU): upside down 4.55 s
    after GUIDED, a fifth of the GUIDED window beyond 1.5 rad, a motor at its maximum in half
    of it."""
    assert real.t_s[-1] == pytest.approx(25.0, abs=0.1)  # GUIDED 42.83 s .. LAND 67.84 s
    assert real.tilt.max() > 2.5
    assert 4.0 < real.first_s(math.pi / 2) < 5.0
    assert 0.1 < real.share_beyond(1.5) < 0.4
    assert 0.4 < real.motor_at_max < 0.7


@pytest.mark.loopback
@pytest.mark.slow
def test_replayed_commands_turn_the_personality_over_as_arducopter(real: Flown,
                                                                  replayed: Flown) -> None:
    """Old way: the logged commands lose the attitude (beyond 1.5 rad, then upside down) at the
    moment they did in ArduCopter, for a like share of the flight, motors at their limit."""
    assert replayed.t_s[-1] == pytest.approx(real.t_s[-1], abs=0.05)
    for f in (real, replayed):  # on the ground, level, motors stopped for 2.5 s after arming
        assert f.tilt[f.t_s < 2.4].max() < 0.05
        assert f.motors[f.motors_t_s < 1.9].max() < 0.05
    assert replayed.tilt.max() > 1.5
    for tilt in (1.5, math.pi / 2):
        assert abs(replayed.first_s(tilt) - real.first_s(tilt)) <= LOST_WITHIN_S, tilt
    ratio = replayed.share_beyond(1.5) / real.share_beyond(1.5)
    assert 1.0 / TILT_SHARE_FACTOR <= ratio <= TILT_SHARE_FACTOR, ratio
    assert abs(replayed.motor_at_max - real.motor_at_max) <= MOTOR_AT_MAX_WITHIN, (
        replayed.motor_at_max, real.motor_at_max)


@pytest.mark.loopback
@pytest.mark.slow
def test_todays_offboard_flies_the_users_configuration(tmp_path: Path,
                                                       lockstep_params: Path) -> None:
    """New way: the user's command line without the 90 s timeouts, against the personality with
    ArduCopter's own EKF timeline: waits for the position estimate, takes off, flies s1 within
    2x of the built-in figures, lands and is disarmed by the autopilot, exit 0."""
    params = _users_params(lockstep_params, tmp_path)
    sitl, url = start_sitl(params, step_ms=4)  # 4 plant steps per target at 250 Hz, as --sitl
    out = tmp_path / "flight"
    try:
        run = subprocess.run(
            [sys.executable, "-m", "smc_offboard.cli.offboard", "--connect", url, "--lockstep",
             "--output", "rates", "--controller", "sosmc_hga", "--scenario", "s1", "--params",
             str(params), "--out", str(out), "--no-figures", "--quiet"],
            capture_output=True, text=True, timeout=300)
    finally:
        stop_sitl(sitl)
    assert run.returncode == 0, run.stderr[-3000:]
    assert "waiting for the autopilot's position estimate" in run.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["completed"] and metrics["output"] == "rates"
    assert metrics["calibration"]["full_scale_thrust_n"] == pytest.approx(76.18, abs=0.01)
    for axis, bound in RMSE_BOUND_M.items():
        assert metrics["rmse"][axis] < bound, (axis, metrics["rmse"])
    # from the flight's own tlog: the EKF's default timeline, take-off, landing, disarm
    conn = mavutil.mavlink_connection(str(out / "flight.tlog"), dialect="common")
    first_position_s, up, modes = None, [], []
    while (m := conn.recv_match(type=["LOCAL_POSITION_NED", "HEARTBEAT"])) is not None:
        if m.get_srcComponent() != 1:
            continue
        if m.get_type() == "HEARTBEAT":
            modes.append((m.custom_mode, bool(m.base_mode & ARMED)))
        else:
            first_position_s = first_position_s or m.time_boot_ms * 1e-3
            up.append(-m.z)
    conn.close()
    assert first_position_s is not None and first_position_s >= 41.5  # "EKF3 IMU0 is using GPS"
    assert (GUIDED, True) in modes and modes[-1] == (LAND, False)
    z = np.array(up)
    assert z.max() > 3.5  # s1 ends at 4 m
    assert abs(z[-1]) < 0.1  # on the ground

