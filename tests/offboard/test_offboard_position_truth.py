"""``--output position`` (``--controller px4_cascade``: the autopilot's own cascade flies the
reference), the option refusals, and metrics on the ground truth of HIL_STATE_QUATERNION."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")
from offboard_helpers import short_scenario  # noqa: E402
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as mav2  # noqa: E402
from smc_sitl import mavlink_decode as sitl_codec  # noqa: E402
from smc_sitl.setpoints import PositionSetpoint as SitlPosition  # noqa: E402

from smc_offboard.analysis.metrics import compute_metrics  # noqa: E402
from smc_offboard.cli.offboard import main  # noqa: E402
from smc_offboard.core import params  # noqa: E402
from smc_offboard.core.types import Reference, VehicleState  # noqa: E402
from smc_offboard.offboard.flight_record import matches_truth  # noqa: E402
from smc_offboard.offboard.outputs import IGNORE_YAW_RATE, position_setpoint  # noqa: E402
from smc_offboard.offboard.telemetry import TruthTracker  # noqa: E402
from smc_offboard.sim.loop import simulate  # noqa: E402
from smc_offboard.wire import link  # noqa: E402


def _state(t: float, x: float = 0.0, yaw: float = 0.0) -> VehicleState:
    return VehicleState(t, (x, 1.0, 2.0), (0.5, 0.0, 0.0), (0.01, -0.02, yaw), (0.1, 0.0, 0.0))


# ------------------------------------------------------------------------------ units
def test_position_output_is_the_reference_in_local_ned_and_the_sitl_reads_it_back():
    """GIVEN a reference (ENU, yaw 0 = east) WHEN encoded as SET_POSITION_TARGET_LOCAL_NED
    THEN it is NED, yaw pi/2 (east), only the yaw rate ignored; the SITL's codec decodes the
    very same reference."""
    ref = Reference((1.0, 2.0, 3.0), (0.1, -0.2, 0.3), (0.01, 0.02, -0.03), 0.0)
    sp = position_setpoint(ref)
    assert sp.type_mask == IGNORE_YAW_RATE == 2048
    assert sp.pos_ned_m == (2.0, 1.0, -3.0) and sp.vel_ned_m_s == (-0.2, 0.1, -0.3)
    assert sp.acc_ned_m_s2 == (0.02, 0.01, 0.03)
    assert sp.yaw_ned_rad == pytest.approx(math.pi / 2)
    msg = link.position_target_local_ned(1234, (1, 1), sp.type_mask, sp.pos_ned_m,
                                         sp.vel_ned_m_s, sp.acc_ned_m_s2, sp.yaw_ned_rad)
    m = mav2.MAVLink(None, 1, 191)
    parsed = m.parse_buffer(msg.pack(m))[0]
    assert parsed.coordinate_frame == mav2.MAV_FRAME_LOCAL_NED
    back = sitl_codec.decode(parsed).setpoint
    assert isinstance(back, SitlPosition)
    np.testing.assert_allclose(back.pos_enu_m, ref.pos_enu_m, atol=1e-6)
    np.testing.assert_allclose(back.vel_enu_m_s, ref.vel_enu_m_s, atol=1e-6)
    np.testing.assert_allclose(back.acc_enu_m_s2, ref.acc_enu_m_s2, atol=1e-6)
    assert back.yaw_enu_rad == pytest.approx(0.0, abs=1e-6)
    assert math.isnan(back.yaw_rate_enu_rad_s)


@pytest.mark.parametrize("argv, says", [
    (["--controller", "px4_cascade", "--output", "rates"],
     "--controller px4_cascade is the autopilot's own cascade"),
    (["--controller", "px4_cascade", "--output", "actuator"], "not --output actuator"),
    (["--output", "position"], "use --controller px4_cascade"),
    (["--controller", "sosmc_hga", "--output", "position"], "sosmc_hga would not run"),
    (["--conditions", "windy"], "need --sitl"),
    (["--udp", "14999", "--seed", "3"], "need --sitl"),
    (["--sitl", "--conditions", "nosuch"], "unknown conditions 'nosuch'"),
])
def test_refused_option_combinations_exit_2_with_one_line(capsys, tmp_path, argv, says):
    assert main([*argv, "--quiet", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0], err


def test_the_sitl_child_gets_the_conditions_and_the_seed(monkeypatch):
    from smc_offboard.cli import offboard as cli

    started: list[list[str]] = []
    monkeypatch.setattr(cli.subprocess, "Popen", lambda cmd, **kw: started.append(cmd))
    args = cli.build_parser().parse_args(["--sitl", "--conditions", "windy", "--seed", "7"])
    cli._start_sitl(args, 14999)
    cmd = started[0]
    assert cmd[cmd.index("--conditions") + 1] == "windy" and cmd[cmd.index("--seed") + 1] == "7"
    cli._start_sitl(cli.build_parser().parse_args(["--sitl"]), 14999)
    assert "--conditions" not in started[1] and "--seed" not in started[1]  # the SITL's ideal


def test_truth_tracker_exact_interpolated_nearest_or_none():
    tr = TruthTracker()
    tr.add(_state(1.000, x=0.0, yaw=math.pi - 0.01))
    tr.add(_state(1.004, x=0.4, yaw=-math.pi + 0.03))
    tr.add(_state(1.002, x=9.0))  # older than the last: ignored
    assert tr.received == 2
    # a telemetry time in ms that is the same instant as a sample in us
    assert tr.at(1004 * 1e-3, 0.006).pos_enu_m[0] == 0.4
    mid = tr.at(1.001, 0.006)
    assert mid.pos_enu_m[0] == pytest.approx(0.1)
    assert mid.euler_rad[2] == pytest.approx(math.pi, abs=1e-9) or mid.euler_rad[2] == (
        pytest.approx(-math.pi, abs=1e-9))  # across +-pi, not through 0
    assert tr.at(1.009, 0.006).pos_enu_m[0] == 0.4  # nearest within the tolerance
    assert tr.at(1.011, 0.006) is None and tr.at(0.990, 0.006) is None


def test_matches_truth_within_hil_resolution_only():
    truth = _state(1.0)
    assert matches_truth(truth, truth)
    half = 0.45 * link.HIL_LAT_RESOLUTION_M
    assert matches_truth(VehicleState(1.0, (half, 1.0 - half, 2.0004), (0.504, 0.0, 0.0),
                                      truth.euler_rad, truth.rates_flu_rad_s), truth)
    assert not matches_truth(VehicleState(1.0, (0.01, 1.0, 2.0), truth.vel_enu_m_s,
                                          truth.euler_rad, truth.rates_flu_rad_s), truth)
    assert not matches_truth(VehicleState(1.0, truth.pos_enu_m, truth.vel_enu_m_s,
                                          (0.01, -0.02, 1e-4), truth.rates_flu_rad_s), truth)


# --------------------------------------------------------------------------- loopback
def _fly(capsys, out: Path, params_dir: Path, *args: str) -> dict:
    """A lockstep flight with ``params_dir`` (the ``lockstep_params`` fixture)."""
    rc = main(["--sitl", "--json", "--quiet", "--no-figures", "--params", str(params_dir),
               "--out", str(out), *args])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    return json.loads(captured.out.strip().splitlines()[-1])


def _sim_px4_cascade(scenario: Path, rate_hz: float) -> dict:
    sc = params.load_scenario(str(scenario))
    res = simulate(sc, "px4_cascade", params.load_gains("px4_cascade"), params.load_vehicle(),
                   params.load_position_loop(), "motors", round(1.0 / (rate_hz * sc.ts_s)))
    return compute_metrics(res.history, sc.name, "px4_cascade")


@pytest.mark.loopback
def test_position_output_takes_off_tracks_s1_and_lands(capsys, tmp_path, lockstep_params):
    """GIVEN the SITL in lockstep, on the ground WHEN ``--controller px4_cascade`` flies 6 s of
    s1 at 100 Hz (take-off, scenario, land) THEN it completes and lands (disarmed), the RMSE
    is within the measured bound (x 0.020, y 0.112, z 0.318 m) and within 15 % or 3 mm of the
    in-process px4_cascade (the same loops, here at the SITL's 500 Hz inner rate); the log has
    the position setpoints and the SMC rows with NaN commands; ideal telemetry is checked
    against the ground truth and scored."""
    sc = short_scenario(tmp_path, "s1", 6.0)
    out = tmp_path / "pos"
    flown = _fly(capsys, out, lockstep_params, "--scenario", str(sc), "--controller",
                 "px4_cascade", "--rate", "100")
    assert flown["completed"] and flown["actuator"] == "mavlink:position"
    assert flown["controller"] == "px4_cascade"
    assert flown["truth"] == "telemetry" and flown["truth_check"] == "HIL_STATE_QUATERNION"
    assert flown["conditions"] == "ideal"
    r = flown["rmse"]
    assert r["x"] < 0.03 and r["y"] < 0.13 and r["z"] < 0.35 and r["psi"] < 0.005
    sim = _sim_px4_cascade(sc, 100.0)
    for k in ("x", "y", "z", "psi"):
        assert abs(r[k] - sim["rmse"][k]) <= max(0.15 * sim["rmse"][k], 0.003), k
    assert flown["chattering"]["thrust"] is None and flown["thrust_n"]["min"] is None
    log = mavutil.mavlink_connection(str(out / "flight.tlog"))
    kinds, smc_thrust, armed = set(), [], []
    while (m := log.recv_match()) is not None:
        kinds.add(m.get_type())
        if (v := link.smc_values(m)) is not None:
            smc_thrust.append(v["thrust_n"])
        if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1:
            armed.append(bool(m.base_mode & 128))
    assert {"SET_POSITION_TARGET_LOCAL_NED", "HIL_STATE_QUATERNION", "HOME_POSITION"} <= kinds
    assert "SET_ACTUATOR_CONTROL_TARGET" not in kinds
    assert smc_thrust and all(math.isnan(v) for v in smc_thrust)
    assert True in armed and armed[-1] is False  # flew, then landed and disarmed


@pytest.mark.loopback
def test_metrics_are_on_the_ground_truth_when_hil_state_quaternion_comes(capsys, tmp_path,
                                                                         lockstep_params):
    """GIVEN a SITL whose estimate has 5 cm white position noise WHEN flown (px4_cascade,
    spawned at s1's initial state) THEN metrics.json says the truth is HIL_STATE_QUATERNION and
    its RMSE is the truth's: the telemetry's (also reported) is larger by the noise, e^2 + s^2;
    the law still saw only the telemetry (it flew on the noise)."""
    cond = tmp_path / "noisy.yaml"
    cond.write_text("seed: 5\nestimate: {pos_sigma_m: [0.05, 0.05, 0.05]}\n")
    sc = short_scenario(tmp_path, "s1", 4.0)
    out = tmp_path / "truth"
    flown = _fly(capsys, out, lockstep_params, "--scenario", str(sc), "--controller",
                 "px4_cascade", "--rate", "100", "--spawn", "scenario", "--no-land",
                 "--conditions", str(cond))
    assert flown["truth"] == "HIL_STATE_QUATERNION" and "truth_check" not in flown
    assert (flown["conditions"], flown["seed"]) == ("noisy", 5)
    seen, true = flown["telemetry_rmse"], flown["rmse"]
    for k in ("x", "y", "z"):
        assert seen[k] ** 2 == pytest.approx(true[k] ** 2 + 0.05**2, rel=0.25), k
    saved = json.loads((out / "metrics.json").read_text())
    assert saved["rmse"] == true and saved["truth"] == "HIL_STATE_QUATERNION"
