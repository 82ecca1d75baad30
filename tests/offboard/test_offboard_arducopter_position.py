"""``smc-offboard --controller px4_cascade --output position`` on the ArduCopter personality
from the ground: MAV_CMD_NAV_TAKEOFF to s3's start height, then GUIDED position, velocity and
acceleration targets (``offboard/ardupilot_actions.py``), s3 cut to 8 s, landed and disarmed.

The bound is a closed form, not a flight's output. s3's d4 turns the attitude kinematically
(2.5 sin 3t rad/s in phi', theta'); without any attitude loop that is an excursion of
2.5 / 3 rad, so no horizontal axis sees more than g (sin 0.83 + sin 0.83) of acceleration
error at 3 rad/s. The personality's position loop (P on position, PID on velocity, the gains
of ``params/gains/px4_cascade.yaml`` it flies) answers an acceleration disturbance a with
X / A = s / ((1 + K_d) s^3 + K_v s^2 + (K_v K_p + K_i) s + K_i K_p), evaluated at 3j; the RMS
of that sine is the bound on each axis's RMSE.
"""

from __future__ import annotations

import math
import os

import pytest

os.environ.setdefault("MAVLINK20", "1")
from offboard_helpers import fast_ekf, fly_s3_from_the_ground  # noqa: E402

from smc_offboard.core import params  # noqa: E402

pytestmark = pytest.mark.loopback

D4_RATE, D4_OMEGA = 2.5, 3.0


def disturbance_rms_bound_m(g: params.PositionGains, gravity: float = 9.81) -> float:
    """RMS position error of the loop ``g`` under the worst horizontal acceleration d4's
    open-loop attitude excursion can give (module docstring)."""
    tilt = D4_RATE / D4_OMEGA
    a = gravity * 2.0 * math.sin(tilt)
    s = complex(0.0, D4_OMEGA)
    den = ((1.0 + g.xy_vel_d) * s**3 + g.xy_vel_p * s**2
           + (g.xy_vel_p * g.xy_p + g.xy_vel_i) * s + g.xy_vel_i * g.xy_p)
    return abs(s / den) * a / math.sqrt(2.0)


def test_position_output_takes_off_with_nav_takeoff_and_flies_s3(capsys, tmp_path,
                                                                  lockstep_params):
    d = fast_ekf(tmp_path, lockstep_params)
    m, _ = fly_s3_from_the_ground(capsys, tmp_path, [
        "--autopilot", "ardupilot", "--vehicle", "ardupilot-quad", "--set-guid-options",
        "--params", str(d), "--controller", "px4_cascade", "--output", "position"],
        autopilot=3)
    assert m["output"] == "position"
    bound = disturbance_rms_bound_m(params.load_gains("px4_cascade", d).position)
    rmse = m["rmse"]
    assert max(rmse["x"], rmse["y"], rmse["z"]) < bound, (rmse, bound)
