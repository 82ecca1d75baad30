"""``smc-offboard --controller sosmc_hw --output rates`` flying the ArduCopter personality
(ArduPilot's default quad, GUID_OPTIONS 8 set by ``--set-guid-options``) from the ground under
s3's d4 = 2.5 sin 3t, whose mismatched part (2.5 rad/s in phi', theta') turns the vehicle and
not ArduCopter's integrated attitude target.

Closed form of ArduCopter's angle loop alone on that target: ATC_ANG_RLL_P = 4.5 /s against a
2.5 rad/s kinematic disturbance at 3 rad/s leaves an attitude error of amplitude
2.5 / |3j + 4.5| = 0.46 rad (RMS 0.33 rad), and it fights the offboard's loop (the take-off
used to stall). With that loop cancelled (``autopilots/ardupilot_target.py``) and the observed
disturbance fed forward the error must be under a third of it, and the flight must take off,
track, land and disarm.
"""

from __future__ import annotations

import math
import os

import pytest

os.environ.setdefault("MAVLINK20", "1")
from offboard_helpers import fast_ekf, fly_s3_from_the_ground  # noqa: E402

pytestmark = pytest.mark.loopback

#: RMS roll/pitch error of ArduCopter's angle P alone under d4's mismatched part.
ANGLE_LOOP_RMS_RAD = 2.5 / math.hypot(3.0, 4.5) / math.sqrt(2.0)


def test_sosmc_hw_rates_fly_s3_on_arducopter_from_the_ground(capsys, tmp_path, lockstep_params):
    m, rms = fly_s3_from_the_ground(capsys, tmp_path, [
        "--autopilot", "ardupilot", "--vehicle", "ardupilot-quad", "--set-guid-options",
        "--params", str(fast_ekf(tmp_path, lockstep_params)), "--controller", "sosmc_hw",
        "--output", "rates"], autopilot=3)
    assert rms < 0.3 * ANGLE_LOOP_RMS_RAD, (rms, ANGLE_LOOP_RMS_RAD)
    assert max(m["rmse"][k] for k in ("x", "y", "z")) < 0.1, m["rmse"]
