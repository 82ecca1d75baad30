"""``smc-offboard --controller sosmc_hw`` flying the PX4 1.15 personality (SIH's quad-x, the
airframe of the shared real-PX4 flights) from the ground with both SET_ATTITUDE_TARGET outputs,
under s3's d4 = 2.5 sin 3t, whose mismatched part (2.5 rad/s in phi', theta') no rate or
attitude loop of the autopilot sees coming.

Closed form of what that costs without the feed-forward of H17/H18: PX4's attitude P
(MC_ROLL_P = 6.5 /s) against a 2.5 rad/s kinematic disturbance at 3 rad/s leaves an attitude
error of amplitude 2.5 / |3j + 6.5| = 0.35 rad (RMS 0.25 rad). With the observed disturbance fed
forward the error must be under a third of that (what is left is the rate loop's lag: 2.5 rad/s
at 3 rad/s behind ~50 ms), and the flight must take off, track, land and disarm.
"""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")
from offboard_helpers import last_heartbeat_armed, short_scenario  # noqa: E402

from smc_offboard.cli.offboard import main  # noqa: E402

pytestmark = pytest.mark.loopback

#: RMS roll/pitch error of PX4's attitude P under d4's mismatched part (module docstring).
P_LOOP_RMS_RAD = 2.5 / math.hypot(3.0, 6.5) / math.sqrt(2.0)


@pytest.mark.parametrize("output", ["rates", "attitude"])
def test_sosmc_hw_flies_s3_on_px4_1_15_from_the_ground(capsys, tmp_path, output,
                                                      lockstep_params):
    sc = short_scenario(tmp_path, "s3", 8.0)
    out = tmp_path / output
    rc = main(["--sitl", "--px4-version", "1.15", "--vehicle", "px4-sihsim-quadx",
               "--controller", "sosmc_hw", "--output", output, "--scenario", str(sc),
               "--json", "--quiet", "--no-figures", "--params", str(lockstep_params),
               "--out", str(out)])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    m = json.loads(captured.out.strip().splitlines()[-1])
    assert m["completed"]
    assert not last_heartbeat_armed(out / "flight.tlog", 12)  # landed and disarmed
    h = np.load(out / "history.npz")
    e_att = np.concatenate([h["phi"] - h["phi_ref"], h["theta"] - h["theta_ref"]])
    rms = float(np.sqrt(np.mean(e_att**2)))  # to the law's attitude reference
    assert rms < 0.3 * P_LOOP_RMS_RAD, (rms, P_LOOP_RMS_RAD)
    assert max(m["rmse"][k] for k in ("x", "y", "z")) < 0.1, m["rmse"]
