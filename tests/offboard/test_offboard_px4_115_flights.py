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

import math
import os

import pytest

os.environ.setdefault("MAVLINK20", "1")
from offboard_helpers import fly_s3_from_the_ground  # noqa: E402

pytestmark = pytest.mark.loopback

#: RMS roll/pitch error of PX4's attitude P under d4's mismatched part (module docstring).
P_LOOP_RMS_RAD = 2.5 / math.hypot(3.0, 6.5) / math.sqrt(2.0)


@pytest.mark.parametrize("output", ["rates", "attitude"])
def test_sosmc_hw_flies_s3_on_px4_1_15_from_the_ground(capsys, tmp_path, output,
                                                      lockstep_params):
    m, rms = fly_s3_from_the_ground(capsys, tmp_path, [
        "--px4-version", "1.15", "--vehicle", "px4-sihsim-quadx", "--controller", "sosmc_hw",
        "--output", output, "--params", str(lockstep_params)], autopilot=12)
    assert rms < 0.3 * P_LOOP_RMS_RAD, (rms, P_LOOP_RMS_RAD)
    assert max(m["rmse"][k] for k in ("x", "y", "z")) < 0.1, m["rmse"]
