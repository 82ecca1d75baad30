"""Issue 24 item 3: shadow mode (``smc-offboard --shadow``).

The go / no-go on numbers, then shadow flights in the lockstep SITL: the autopilot's own
controller flies s2 on position setpoints (nothing else sent), ``sosmc_hw`` runs beside it, its
would-be setpoints and the autopilot's ATTITUDE_TARGET go into history.npz, metrics.json
``shadow`` says GO (PX4 1.15, ArduCopter) and ``smc-log report`` of the flight shows both and the
same verdict; a deliberately bad gain (the x-y loop's kp 10 x) gives NO-GO naming why.
"""

from __future__ import annotations

import json
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from offboard_helpers import fast_ekf, main, short_scenario

from smc_offboard.cli import log as smc_log
from smc_offboard.core import frames, params
from smc_offboard.offboard.shadow import COLUMNS, autopilot_target, verdict
from smc_offboard.wire import link

#: spawned at s2's start at 100 Hz (cheaper); home, the envelope floor's origin, is the spawn
PX4_115 = ["--px4-version", "1.15", "--vehicle", "px4-sihsim-quadx", "--spawn", "scenario",
           "--rate", "100", "--min-altitude", "-5"]
ARDUCOPTER = ["--autopilot", "ardupilot", "--vehicle", "ardupilot-quad"]
ENV = params.load_envelope()


class _Target:
    def __init__(self, q, rates, thrust):
        self.q, self.thrust = q, thrust
        self.body_roll_rate, self.body_pitch_rate, self.body_yaw_rate = rates


def _columns(n=100, **law_offsets) -> dict[str, np.ndarray]:
    t = np.linspace(0.0, 1.0, n)
    cols = {c: np.zeros(n) for c in COLUMNS}
    for a in ("phi", "theta", "p", "q", "r"):
        cols[f"ap_{a}"] = 0.1 * np.sin(3 * t)
        cols[f"law_{a}"] = cols[f"ap_{a}"] + law_offsets.get(a, 0.0)
    cols["ap_thrust"] = 0.5 + 0.01 * t
    cols["law_thrust"] = cols["ap_thrust"] + law_offsets.get("thrust", 0.0)
    return cols


def test_the_autopilots_attitude_target_in_the_papers_frames():
    """GIVEN an ATTITUDE_TARGET (NED/FRD) made from the ENU/FLU Euler angles (0.2, 0.1, 0.3)
    THEN phi 0.2, theta 0.1 back, its thrust, the rates in FLU; absent or non-finite: NaN."""
    q = frames.quat_enu_to_ned(frames.quat_from_euler((0.2, 0.1, 0.3)))
    got = autopilot_target(_Target(q, (0.5, 0.4, -0.3), 0.55))
    assert got[:3] == pytest.approx((0.2, 0.1, 0.55))
    assert got[3:] == pytest.approx(frames.frd_to_flu((0.5, 0.4, -0.3)))
    assert all(math.isnan(v) for v in autopilot_target(None))
    assert all(math.isnan(v) for v in autopilot_target(_Target(q, (math.nan, 0, 0), 0.5)))


def test_go_and_each_no_go_reason_on_numbers():
    """GIVEN the law within 0.02 of the autopilot THEN GO; 0.3 rad off in roll, NaN steps,
    10 % of the steps clipped, no ATTITUDE_TARGET, body rates beyond the envelope: NO-GO with
    that reason."""
    ok = verdict(_columns(phi=0.02, thrust=0.02), ENV, "sosmc_hw")
    assert ok["go"] and ok["line"].startswith("shadow sosmc_hw: GO: ")
    assert ok["difference"]["phi"]["rms"] == pytest.approx(0.02)
    assert ok["difference"]["thrust"]["max"] == pytest.approx(0.02)
    off = verdict(_columns(phi=0.3), ENV, "sosmc_hw")
    assert not off["go"] and "phi differs from the autopilot's by 0.300 RMS" in off["reason"]
    nan = _columns()
    nan["law_thrust"][:5] = math.nan
    assert "non-finite on 5 of 100 steps" in verdict(nan, ENV, "x")["reason"]
    sat = _columns()
    sat["law_clipped"][:10] = 1.0
    assert "clipped (thrust or rate limits) on 10.0 %" in verdict(sat, ENV, "x")["reason"]
    silent = _columns()
    silent["ap_thrust"][:] = math.nan
    assert "no ATTITUDE_TARGET" in verdict(silent, ENV, "x")["reason"]
    fast = _columns()
    fast["law_p"][:] = math.radians(700.0)
    fast["ap_p"][:] = math.radians(700.0)
    assert "body rates reach 700 deg/s" in verdict(fast, ENV, "x")["reason"]


def _shadow_flight(tmp_path: Path, capsys, argv: list[str]) -> tuple[Path, dict, str]:
    out = tmp_path / "out"
    rc = main(["--sitl", *argv, "--shadow", "--quiet", "--no-figures", "--out", str(out),
               "--scenario", str(short_scenario(tmp_path, "s2", 5.0))])
    err = capsys.readouterr().err
    assert rc == 0, err
    metrics = json.loads((out / "metrics.json").read_text())
    return out, metrics, err


def _only_position_setpoints(tlog: Path) -> set[str]:
    return {m.get_type() for _, m in link.LogStream(tlog)
            if m.get_srcComponent() == link.OFFBOARD_COMPID and m.get_type().startswith("SET_")}


@pytest.mark.loopback
def test_px4_1_15_shadow_flight_is_go_and_smc_log_report_shows_both(tmp_path, capsys):
    """GIVEN PX4 1.15 flying s2 on its own cascade WHEN sosmc_hw shadows it THEN only position
    setpoints were sent, history.npz has both, GO; smc-log report prints the GO line, writes the
    per-axis table and shadow.png, and its metrics.json says the same."""
    out, m, err = _shadow_flight(tmp_path, capsys, PX4_115)
    sh = m["shadow"]
    assert sh["go"] is True, sh["line"]
    assert f"smc-offboard: {sh['line']}" in err
    assert sh["steps"] >= 499 and sh["autopilot_steps"] == sh["steps"]
    assert sh["saturated_fraction"] <= 0.05 and sh["difference"]["theta"]["rms"] < 0.2
    assert _only_position_setpoints(out / "flight.tlog") == {"SET_POSITION_TARGET_LOCAL_NED"}
    h = np.load(out / "history.npz")
    assert len(h["law_thrust"]) == len(h["ap_thrust"]) == len(h["shadow_t_s"]) == sh["steps"]
    diff = h["law_phi"] - h["ap_phi"]
    assert float(np.sqrt(np.mean(diff**2))) == pytest.approx(sh["difference"]["phi"]["rms"])
    assert np.all(np.isfinite(h["thrust_n"]))  # the SMC rows carry the law's commands
    report = tmp_path / "report"
    rc = smc_log.main(["report", str(out / "flight.tlog"), "--out", str(report)])
    rerr = capsys.readouterr().err
    assert rc == 0, rerr
    assert re.search(r"flight\.tlog: shadow sosmc_hw: GO: ", rerr), rerr
    text = (report / "summary.txt").read_text()
    assert "law - autopilot (ATTITUDE_TARGET)" in text and "roll [rad]" in text
    assert (report / "shadow.png").stat().st_size > 10_000
    assert json.loads((report / "metrics.json").read_text())["shadow"]["go"] is True


@pytest.mark.loopback
def test_arducopter_shadow_flight_is_go(tmp_path, capsys):
    """GIVEN ArduCopter flying s2 in GUIDED on position targets (NAV_TAKEOFF first) WHEN
    sosmc_hw shadows it THEN GO, the autopilot's ATTITUDE_TARGET beside every step."""
    d = fast_ekf(tmp_path, params.PARAMS_DIR)
    out, m, _ = _shadow_flight(tmp_path, capsys, [*ARDUCOPTER, "--params", str(d)])
    assert m["shadow"]["go"] is True, m["shadow"]["line"]
    assert m["shadow"]["autopilot_steps"] == m["shadow"]["steps"] > 1000
    assert _only_position_setpoints(out / "flight.tlog") == {"SET_POSITION_TARGET_LOCAL_NED"}


@pytest.mark.loopback
def test_a_bad_gain_in_the_shadow_is_no_go_naming_why(tmp_path, capsys):
    """GIVEN sosmc_hw with its x-y loop's kp 10 x (xy_kp_1_s2 90) WHEN it shadows PX4 1.15
    THEN NO-GO: its roll and pitch far from the autopilot's, named with the numbers."""
    d = tmp_path / "params"
    shutil.copytree(params.PARAMS_DIR, d)
    gains = d / "gains" / "sosmc_hw.yaml"
    gains.write_text(re.sub(r"^xy_kp_1_s2: .*$", "xy_kp_1_s2: 90.0", gains.read_text(),
                            flags=re.M))
    _, m, err = _shadow_flight(tmp_path, capsys, [*PX4_115, "--params", str(d)])
    sh = m["shadow"]
    assert sh["go"] is False
    assert re.search(r"its (phi|theta) differs from the autopilot's by 0\.\d+ RMS", sh["reason"])
    assert "shadow sosmc_hw: NO-GO: " in err
