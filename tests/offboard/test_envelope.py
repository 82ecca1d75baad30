"""Issue 24 item 2: the envelope that hands control back.

The limits on numbers (no I/O), the file and its flags (one line naming file and key or flag,
exit 2), then flights in the lockstep SITL that breach each limit: the offboard asks for the
autopilot's position hold at the control step of the breach (PX4 1.15: AUTO.LOITER, ArduCopter:
BRAKE), sends none of the law's setpoints after it, waits for a HEARTBEAT that says the hold,
writes metrics.json ``envelope_breach`` and exits 1 with one line naming the limit and by how
much.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from offboard_helpers import fast_ekf, main, short_scenario

from smc_offboard.control.sosmc_hw import HardwareSOSMC
from smc_offboard.core import params
from smc_offboard.core.types import Command, Reference, VehicleState
from smc_offboard.offboard.envelope import Envelope, pinned_side
from smc_offboard.offboard.outputs import ActuatorSetpoint, AttitudeSetpoint
from smc_offboard.wire import flight_modes as fm
from smc_offboard.wire import link

PX4, ARDUPILOT = fm.MAV_AUTOPILOT_PX4, fm.MAV_AUTOPILOT_ARDUPILOTMEGA
DO_SET_MODE = 176
PX4_LOITER = fm.px4_custom_mode(4, 3)
ARDUCOPTER_BRAKE = 17
PX4_115 = ["--px4-version", "1.15", "--vehicle", "px4-sihsim-quadx"]
ARDUCOPTER = ["--autopilot", "ardupilot", "--vehicle", "ardupilot-quad", "--set-guid-options"]
ENV = params.load_envelope()


def _state(t=1.0, pos=(0.0, 0.0, 2.0), euler=(0.0, 0.0, 0.0), rates=(0.0, 0.0, 0.0)):
    return VehicleState(t, pos, (0.0, 0.0, 0.0), euler, rates)


def _ref(pos=(0.0, 0.0, 2.0)):
    return Reference(pos, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)


# ---------------------------------------------------------------------------------------- numbers
def test_each_limit_on_numbers_names_itself_the_value_and_the_bound():
    """GIVEN the shipped envelope WHEN a state beyond one limit is checked THEN that limit, its
    value and bound; inside every limit, or outside the checked phases: None."""
    env = Envelope(ENV)
    assert env.check(_state(), _ref(), 0, "scenario") is None
    cases = [(_state(euler=(math.radians(65), 0.0, 0.0)), "tilt", 65.0, 60.0),
             (_state(rates=(0.0, math.radians(650), 0.0)), "body rate", 650.0, 600.0),
             (_state(pos=(0.0, 0.0, 16.0)), "altitude", 16.0, 15.0),
             (_state(pos=(8.0, 7.0, 2.0)), "geofence", math.hypot(8, 7), 10.0)]
    for s, limit, value, bound in cases:
        b = Envelope(ENV).check(s, _ref(s.pos_enu_m), 0, "takeoff")
        assert b is not None and b.limit == limit, (limit, b)
        assert b.value == pytest.approx(value) and b.bound == bound
        assert f"by {abs(value - bound):.3f}" in b.text()
    floor = _state(pos=(0.0, 0.0, 0.1))
    assert Envelope(ENV).check(floor, _ref(floor.pos_enu_m), 0, "takeoff") is None
    assert Envelope(ENV).check(floor, _ref(floor.pos_enu_m), 0, "scenario").limit == "altitude"
    far = _state(pos=(0.0, 0.0, 40.0), euler=(1.2, 0.0, 0.0))
    for phase in ("prestream", "landing", "nav_takeoff"):
        assert Envelope(ENV).check(far, _ref(), 0, phase) is None


def test_a_box_fence_and_the_held_limits_trip_only_after_their_time():
    """GIVEN a 2 x 1 m box THEN |north| 1.2 m breaches it, east 1.9 does not; tracking error
    and saturation (the thrust at one end) breach only once held longer than their time, and
    start anew when they end (or the thrust goes to the other end)."""
    box = Envelope(params.replace_checked(ENV, {"fence": "box", "fence_half_x_m": 2.0,
                                                "fence_half_y_m": 1.0}))
    assert box.check(_state(pos=(1.9, 0.0, 2.0)), _ref((1.9, 0.0, 2.0)), 0, "takeoff") is None
    b = box.check(_state(pos=(0.0, -1.2, 2.0)), _ref((0.0, -1.2, 2.0)), 0, "takeoff")
    assert b is not None and b.limit == "geofence" and "north" in b.detail
    env = Envelope(ENV)
    off = _ref((2.0, 0.0, 2.0))  # 2 m away, beyond 1.5 m
    assert env.check(_state(t=1.0), off, 0, "scenario") is None
    assert env.check(_state(t=1.9), off, 0, "scenario") is None
    assert env.check(_state(t=2.0), _ref(), 0, "scenario") is None  # back: reset
    assert env.check(_state(t=2.5), off, 0, "scenario") is None
    b = env.check(_state(t=3.6), off, 0, "scenario")
    assert b is not None and b.limit == "tracking error" and b.value == pytest.approx(2.0)
    sat = Envelope(ENV)
    assert sat.check(_state(t=0.5, pos=(0.0, 0.0, 0.05)), _ref(), 1, "takeoff") is None
    b = sat.check(_state(t=3.0, pos=(0.0, 0.0, 0.05)), _ref(), 1, "takeoff")
    assert b is None  # on the ground in the take-off: the take-off's watchdog's
    assert sat.check(_state(t=1.0), _ref(), 1, "takeoff") is None
    assert sat.check(_state(t=1.5), _ref(), 0, "takeoff") is None
    assert sat.check(_state(t=1.6), _ref(), 1, "takeoff") is None
    assert sat.check(_state(t=3.5), _ref(), 1, "takeoff") is None  # 1.9 s, within 2 s
    assert sat.check(_state(t=2.0), _ref(), -1, "takeoff") is None  # the other end: anew
    assert sat.check(_state(t=3.9), _ref(), -1, "takeoff") is None
    b = sat.check(_state(t=4.1), _ref(), -1, "takeoff")
    assert b is not None and b.limit == "saturation" and b.value == pytest.approx(2.1)
    assert "least thrust" in b.detail
    nan = env.non_finite(_state(t=4.2), "scenario")
    assert nan.limit == "law output" and "non-finite command at t = 4.200 s" in nan.text()
    assert nan.as_json()["value"] is None


def test_the_thrust_pinned_at_an_end_of_its_range():
    """GIVEN clipped setpoints THEN +1 at full, -1 at least thrust, 0 when only a torque was
    clipped or nothing was."""
    assert pinned_side(ActuatorSetpoint((0.2, 0.0, 0.0, 1.0), True), (0.0, 1.0)) == 1
    assert pinned_side(ActuatorSetpoint((1.0, 0.0, 0.0, 0.6), True), (0.0, 1.0)) == 0
    assert pinned_side(ActuatorSetpoint((0.0, 0.0, 0.0, 1.0), False), (0.0, 1.0)) == 0
    sp = AttitudeSetpoint(7, (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.08, True)
    assert pinned_side(sp, (0.08, 1.0)) == -1 and pinned_side(sp, (0.0, 1.0)) == 0


def test_bad_envelope_files_and_flags_are_one_line_naming_file_key_or_flag(tmp_path, capsys):
    """GIVEN an unknown key, a negative tilt, a floor above the ceiling, a bad --fence
    THEN exit 2 before anything is opened, one line naming the file and key, or the flag."""
    bad = tmp_path / "env.yaml"
    data = yaml.safe_load((params.PARAMS_DIR / "envelope.yaml").read_text())
    out = tmp_path / "out"
    for change, words in (({"max_tilt": 30.0}, [str(bad), "max_tilt: unknown key"]),
                          ({"max_tilt_deg": -1.0}, [str(bad), "max_tilt_deg: must be > 0"]),
                          ({"min_altitude_m": 20.0}, [str(bad), "min_altitude_m: must be <"])):
        bad.write_text(yaml.safe_dump({**data, **change}))
        assert main(["--sitl", "--envelope", str(bad), "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and all(w in err for w in words), err
    for argv, words in ((["--max-tilt", "0"], ["--max-tilt", "max_tilt_deg", "must be > 0"]),
                        (["--fence", "sphere:3"], ["--fence sphere:3", "cylinder:R or box:X,Y"]),
                        (["--fence", "box:1,-2"], ["--fence box:1,-2", "fence_half_y_m"]),
                        (["--min-altitude", "30"], ["--min-altitude", "must be below"]),
                        (["--shadow", "--controller", "px4_cascade"], ["--shadow", "px4_cascade"])):
        assert main(["--sitl", *argv, "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and all(w in err for w in words), err
    assert not out.exists()


# ---------------------------------------------------------------------------------------- flights
def _in_scenario(ref: Reference) -> bool:
    """s1's reference 0.5 s into the scenario (z = 2 + 0.1 t; the take-off ends at 1 m)."""
    return ref.pos_enu_m[2] > 2.05


def _sent_after_breach(tlog: Path, autopilot: int) -> tuple[list[str], bool]:
    """What the offboard sent after the STATUSTEXT "SMC envelope breach", and whether a
    HEARTBEAT of the autopilot said the hold after it."""
    hold = PX4_LOITER if autopilot == PX4 else ARDUCOPTER_BRAKE
    seen, held, sent = False, False, []
    for _, m in link.LogStream(tlog):
        kind = m.get_type()
        if kind == "STATUSTEXT" and "SMC envelope breach" in link.statustext_str(m):
            seen = True
        elif seen and kind == "HEARTBEAT" and m.get_srcComponent() == 1:
            held = held or m.custom_mode == hold
        elif seen and m.get_srcComponent() == link.OFFBOARD_COMPID and (
                kind.startswith("SET_") or kind == "COMMAND_LONG"):
            if kind == "COMMAND_LONG":
                sent.append(f"COMMAND_LONG {m.command} {m.param2:g} {m.param3:g}")
            elif kind == "SET_ATTITUDE_TARGET":  # a lockstep tick must be neutral
                sent.append(f"{kind} {m.thrust:g}")
            else:
                sent.append(kind)
    return sent, held


def _fly_into(tmp_path, capsys, argv: list[str], autopilot: int, limit: str,
              phase: str = "scenario", scored: bool = True) -> dict:
    """Fly ``argv`` (lockstep SITL); assert the hand-back: exit 1, one line naming the limit,
    DO_SET_MODE hold the first thing sent after the breach, nothing of the law's after it, a
    HEARTBEAT in the hold, metrics.json ``envelope_breach`` (with the scored rows in
    history.npz when ``scored``: some of the scenario was flown). Returns it."""
    out = tmp_path / "out"
    rc = main(["--sitl", *argv, "--quiet", "--no-figures", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 1, err
    lines = [ln for ln in err.splitlines() if "envelope breach" in ln]
    assert len(lines) == 1 and f"envelope breach: {limit}" in lines[0], err
    mode = "AUTO.LOITER" if autopilot == PX4 else "BRAKE"
    assert lines[0].endswith(f"the autopilot holds ({mode}, confirmed by its HEARTBEAT); "
                             "nothing more asked"), lines[0]
    sent, held = _sent_after_breach(out / "flight.tlog", autopilot)
    hold = "4 3" if autopilot == PX4 else f"{ARDUCOPTER_BRAKE} 0"
    assert sent and sent[0] == f"COMMAND_LONG {DO_SET_MODE} {hold}", sent
    assert all(s in ("SET_ATTITUDE_TARGET 0", "SET_ACTUATOR_CONTROL_TARGET")
               for s in sent[1:]), sent
    assert held
    metrics = json.loads((out / "metrics.json").read_text())
    b = metrics["envelope_breach"]
    assert b["limit"] == limit and b["phase"] == phase and metrics["completed"] is False
    assert (out / "history.npz").exists() is scored
    return b


@pytest.mark.loopback
def test_px4_1_15_leaving_a_box_fence_holds_in_auto_loiter(tmp_path, capsys):
    """GIVEN s1 (the helix of radius 1 m about the take-off point) and a box |north| <= 0.5 m
    WHEN the helix leaves it THEN AUTO.LOITER, exit 1, the fence and by how much."""
    b = _fly_into(tmp_path, capsys, [*PX4_115, "--fence", "box:1.5,0.5", "--scenario",
                                     str(short_scenario(tmp_path, "s1", 4.0))], PX4, "geofence")
    assert 0.5 < b["value"] < 0.6 and b["bound"] == 0.5


@pytest.mark.loopback
def test_arducopter_law_output_nan_holds_in_brake(tmp_path, capsys, monkeypatch):
    """GIVEN ArduCopter and a law that outputs NaN 0.5 s into the scenario THEN BRAKE (not
    exit 4), the law's output named."""
    real = HardwareSOSMC.update

    def garbage(self, t, s, ref, dt):
        cmd, status = real(self, t, s, ref, dt)
        return (Command(math.nan, cmd.torque_flu_nm), status) if _in_scenario(ref) else (
            cmd, status)

    monkeypatch.setattr(HardwareSOSMC, "update", garbage)
    d = fast_ekf(tmp_path, params.PARAMS_DIR)
    b = _fly_into(tmp_path, capsys, [*ARDUCOPTER, "--params", str(d), "--scenario",
                                     str(short_scenario(tmp_path, "s1", 3.0))], ARDUPILOT,
                  "law output")
    assert b["value"] is None and "non-finite" in b["detail"]


@pytest.mark.loopback
def test_px4_1_15_law_saturating_its_thrust_holds(tmp_path, capsys, monkeypatch):
    """GIVEN a law asking 3 x its thrust from 0.5 s into the scenario (clipped at full throttle)
    WHEN held beyond --saturation-hold 0.2 s THEN AUTO.LOITER before the vehicle climbs away."""
    real = HardwareSOSMC.update

    def saturating(self, t, s, ref, dt):
        cmd, status = real(self, t, s, ref, dt)
        return (Command(3.0 * cmd.thrust_n, cmd.torque_flu_nm), status) if _in_scenario(
            ref) else (cmd, status)

    monkeypatch.setattr(HardwareSOSMC, "update", saturating)
    b = _fly_into(tmp_path, capsys, [*PX4_115, "--saturation-hold", "0.2", "--scenario",
                                     str(short_scenario(tmp_path, "s1", 3.0))], PX4, "saturation")
    assert b["value"] >= 0.2 and b["t_s"] > 0


@pytest.mark.loopback
def test_arducopter_the_altitude_band_and_a_tilt_limit(tmp_path, capsys):
    """GIVEN s1 (starts 1 m above the take-off point, 1 m below its reference, and climbs)
    WHEN --max-altitude 1.8 THEN the ceiling in the scenario; WHEN --min-altitude 1.2 THEN the
    floor as the scenario starts; WHEN --max-tilt 3 THEN the tilt (in the take-off, which
    moves 1 m sideways)."""
    d = fast_ekf(tmp_path, params.PARAMS_DIR)
    sc = str(short_scenario(tmp_path, "s1", 4.0))
    b = _fly_into(tmp_path, capsys, [*ARDUCOPTER, "--params", str(d), "--max-altitude", "1.8",
                                     "--scenario", sc], ARDUPILOT, "altitude")
    assert b["bound"] == 1.8 and 1.8 < b["value"] < 1.9 and b["detail"] == "ceiling"
    (tmp_path / "out" / "metrics.json").unlink()
    b = _fly_into(tmp_path, capsys, [*ARDUCOPTER, "--params", str(d), "--min-altitude", "1.2",
                                     "--scenario", sc], ARDUPILOT, "altitude", scored=False)
    assert b["detail"] == "floor" and 0.9 < b["value"] < 1.2 and b["t_s"] > 0
    (tmp_path / "out" / "metrics.json").unlink()
    b = _fly_into(tmp_path, capsys, [*ARDUCOPTER, "--params", str(d), "--max-tilt", "3",
                                     "--scenario", sc], ARDUPILOT, "tilt", phase="takeoff",
                  scored=False)
    assert 3.0 < b["value"] < 4.0


@pytest.mark.loopback
def test_px4_1_15_a_gust_it_cannot_follow_trips_tracking_error_and_body_rate(tmp_path, capsys):
    """GIVEN s1 spawned at its start (the SITL's disturbance clock starts with OFFBOARD) with
    an 8 m/s^2 push east for 4 s from 0.5 s (the x-y PD's steady error
    8 / kp = 2 m, beyond the default 1.5 m) THEN tracking error once held 1 s; with
    --max-body-rate 20 THEN the body rate as the vehicle leans into the push."""
    d = yaml.safe_load(short_scenario(tmp_path, "s1", 6.0).read_text())
    d["disturbances"] = [{"kind": "pulse", "amplitude": 8.0, "start_s": 0.5, "stop_s": 4.5,
                          "channels": [17]}]
    sc = tmp_path / "gust.yaml"
    sc.write_text(yaml.safe_dump(d))
    # spawned: the push's clock starts with OFFBOARD; home, the floor's origin, is the spawn
    spawned = [*PX4_115, "--spawn", "scenario", "--min-altitude", "-5", "--scenario", str(sc)]
    b = _fly_into(tmp_path, capsys, spawned, PX4, "tracking error")
    assert b["value"] > 1.5 and b["t_s"] > 0
    h = np.load(tmp_path / "out" / "history.npz")
    assert float(h["t_s"][-1]) < 4.5  # handed back while the push went on
    (tmp_path / "out" / "metrics.json").unlink()
    b = _fly_into(tmp_path, capsys, [*spawned, "--max-body-rate", "20"], PX4, "body rate")
    assert b["value"] > 20.0 and b["bound"] == 20.0
