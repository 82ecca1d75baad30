"""An ``--identify`` flight of the built-in SITL's ArduCopter personality, whose tlog has the
motors (SERVO_OUTPUT_RAW, as ArduCopter streams it) and no ACTUATOR_CONTROL_TARGET (ArduPilot
has none): the PWMs are ArduCopter's output chain of what it flew, and ``smc-log identify``
recovers ``ardupilot-quad`` from them (issue 25, the end-to-end path's first two commands).

Expected values from the vehicle file and ArduPilot's formulas written out here (not the code
under test): ``AP_MotorsMulticopter::thrust_to_actuator`` / ``output_to_pwm`` with MOT_THST_EXPO
0.65, MOT_SPIN_MIN / MAX 0.15 / 0.95, MOT_PWM 1000..2000 (the shared log's PARM), SIM_Motor's
thrust (1 - e) c + e c^2 of the same expo, rotor full thrust b W^2 of ``ardupilot-quad.yaml``."""

from __future__ import annotations

import math
import os
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

os.environ.setdefault("MAVLINK20", "1")
from identify_helpers import file_ratios, shipped  # noqa: E402
from pymavlink import mavutil  # noqa: E402

from smc_offboard.cli.log import main as log_main  # noqa: E402
from smc_offboard.cli.offboard import main as offboard_main  # noqa: E402

pytestmark = pytest.mark.loopback

EXPO, SPIN_MIN, SPIN_MAX, PWM_MIN, PWM_MAX = 0.65, 0.15, 0.95, 1000.0, 2000.0
RATIOS = ("hover_fraction", "thrust_eff", "torque_eff_x", "torque_eff_y", "torque_eff_z")


def _pwm_of_thrust(t: float) -> float:
    """thrust_to_actuator then output_to_pwm (before the truncation)."""
    c = ((EXPO - 1.0) + math.sqrt((1.0 - EXPO) ** 2 + 4.0 * EXPO * t)) / (2.0 * EXPO)
    return PWM_MIN + (PWM_MAX - PWM_MIN) * (SPIN_MIN + (SPIN_MAX - SPIN_MIN) * c)


def _thrust_of_pwm(pwm: np.ndarray) -> np.ndarray:
    """SIM_Motor: the command over MOT_SPIN_MIN..MAX, thrust fraction (1 - e) c + e c^2."""
    a = (pwm - PWM_MIN) / (PWM_MAX - PWM_MIN)
    c = np.clip((a - SPIN_MIN) / (SPIN_MAX - SPIN_MIN), 0.0, 1.0)
    return (1.0 - EXPO) * c + EXPO * c * c


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory, lockstep_params: Path) -> Path:
    """``smc-offboard --sitl --autopilot ardupilot --vehicle ardupilot-quad --set-guid-options
    --identify``, the personality's EKF ready after 1.5 s (not the shared log's 41.5 s)."""
    root = tmp_path_factory.mktemp("ap-identify")
    d = root / "params"
    shutil.copytree(lockstep_params, d)
    ap = yaml.safe_load((d / "ardupilot.yaml").read_text())
    ap["ekf"].update(origin_s=1.0, warmup_s=1.5)
    (d / "ardupilot.yaml").write_text(yaml.safe_dump(ap))
    out = root / "flight"
    assert offboard_main(["--sitl", "--autopilot", "ardupilot", "--vehicle", "ardupilot-quad",
                          "--set-guid-options", "--identify", "--params", str(d), "--out",
                          str(out), "--quiet", "--no-figures"]) == 0
    return out / "flight.tlog"


def _messages(tlog: Path) -> dict[str, list[Any]]:
    m = mavutil.mavlink_connection(str(tlog))
    out: dict[str, list[Any]] = {}
    while (msg := m.recv_match(type=["SERVO_OUTPUT_RAW", "ACTUATOR_CONTROL_TARGET",
                                     "HIL_STATE_QUATERNION"])) is not None:
        if msg.get_srcSystem() == 1:
            out.setdefault(msg.get_type(), []).append(msg)
    return out


def test_servo_output_raw_is_arducopters_pwm_of_the_thrust_it_flew(flight: Path) -> None:
    """GIVEN the flight's tlog (real pymavlink) THEN it has SERVO_OUTPUT_RAW at the control rate
    (250 Hz, asked for by the offboard) and no ACTUATOR_CONTROL_TARGET; motors 1-4 carry PWMs,
    the rest 0; in the level hover all four sit at ArduCopter's PWM of the vehicle file's hover
    thrust m g / (4 b W^2); and the total thrust SIM_Motor makes of the PWMs is what the
    plant's true vertical motion says it was (m (g + a_up) plus the file's body-z drag, while
    hovering, through the collective step and the descent)."""
    msgs = _messages(flight)
    assert "ACTUATOR_CONTROL_TARGET" not in msgs
    servo = msgs["SERVO_OUTPUT_RAW"]
    t = np.array([s.time_usec for s in servo]) * 1e-6
    pwm = np.array([[s.servo1_raw, s.servo2_raw, s.servo3_raw, s.servo4_raw] for s in servo],
                   float)
    assert all(s.servo5_raw == 0 and s.servo8_raw == 0 for s in servo)
    assert np.median(np.diff(t)) == pytest.approx(0.004, abs=1e-4)
    v = yaml.safe_load(shipped("ardupilot-quad").read_text())
    rotor_n = v["thrust_coeff_n_s2"] * v["omega_max_rad_s"] ** 2
    hover = v["mass_kg"] * v["gravity_m_s2"] / (4.0 * rotor_n)
    hil = msgs["HIL_STATE_QUATERNION"]
    th = np.array([h.time_usec for h in hil]) * 1e-6
    a_up = np.interp(t, th, [-h.zacc * 9.80665e-3 for h in hil])  # NED mG with g added
    v_up = np.interp(t, th, [-h.vz * 0.01 for h in hil])
    flying = pwm.min(axis=1) > PWM_MIN + 200
    level = flying & (np.ptp(pwm, axis=1) <= 2) & (np.abs(v_up) < 0.02)
    assert np.count_nonzero(level) > 100
    assert np.median(pwm[level]) == pytest.approx(_pwm_of_thrust(hover), abs=1.5)
    thrust_n = rotor_n * _thrust_of_pwm(pwm).sum(axis=1)
    drag_n = v["drag_linear_n_s_m"][2] * v_up + v["drag_quadratic_n_s2_m2"][2] * v_up * np.abs(
        v_up)
    airborne = flying & (t > t[flying][0] + 3.0) & (t < t[flying][-1] - 3.0)
    want = v["mass_kg"] * (v["gravity_m_s2"] + a_up) + drag_n
    err = np.abs(thrust_n[airborne] / want[airborne] - 1.0)
    assert np.median(err) < 0.005 and np.percentile(err, 95) < 0.02, np.percentile(err, 95)


def test_identify_takes_the_torques_from_the_motors_and_recovers_the_vehicle(
        flight: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """GIVEN the tlog with only SERVO_OUTPUT_RAW for the motors THEN ``smc-log identify`` says
    the torques came from it and recovers ``ardupilot-quad``'s hover fraction, thrust and
    torque effectiveness within 5 % and its zero motor time constant within 5 ms."""
    out = tmp_path / "id"
    rc = log_main(["identify", str(flight), "--mass-kg", "3.0", "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    md = (out / "identification.md").read_text()
    assert "torque: SERVO_OUTPUT_RAW motors 1-4" in md
    got, want = file_ratios(out / "vehicle.yaml"), file_ratios(shipped("ardupilot-quad"))
    for k in RATIOS:
        assert got[k] == pytest.approx(want[k], rel=0.05), k
    assert got["tau"] <= 0.005
