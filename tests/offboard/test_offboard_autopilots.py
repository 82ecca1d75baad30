"""Flying real autopilots: what smc-offboard reads from PX4 1.15 and ArduCopter and how it
keeps its commands inside what they follow (issues 10 and 14).

Pure parts (limits in the autopilots' units, the thrust scale, the rate limiter, the tilt
limit, the PARAM protocol) against numbers from the autopilots' sources; the flight against
scripted autopilots on 127.0.0.1 (marker ``loopback``) that send real pymavlink messages as
PX4 and ArduPilot do (tests/offboard/fake_autopilots.py)."""

from __future__ import annotations

import math
import os
import struct
from pathlib import Path

import pytest

os.environ.setdefault("MAVLINK20", "1")
from fake_autopilots import (  # noqa: E402
    ARDUCOPTER_PARAMS,
    ARM,
    GUIDED,
    PX4_OFFBOARD,
    PX4_PARAMS,
    SET_MODE,
    FakeAutopilot,
)
from offboard_helpers import INT32, REAL32, param_value_args  # noqa: E402
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

from smc_offboard.cli.offboard import main  # noqa: E402
from smc_offboard.core import params  # noqa: E402
from smc_offboard.offboard.calibration import (  # noqa: E402
    Limits,
    RateLimiter,
    limit_tilt,
    limits_from_params,
    rate_surface_delta,
    thrust_scale,
)
from smc_offboard.offboard.parameters import RETRIES, ParamClient  # noqa: E402
from smc_offboard.wire import flight_modes as fm  # noqa: E402
from smc_offboard.wire import link  # noqa: E402

AP, PX4 = fm.MAV_AUTOPILOT_ARDUPILOTMEGA, fm.MAV_AUTOPILOT_PX4
DEG = math.pi / 180.0


# ------------------------------------------------------------------------------ limits
def test_ardupilot_limits_in_arducopters_units_and_zero_means_none():
    """ATC_RATE_*_MAX deg/s (0 = none), ATC_ACCEL_*_MAX cdeg/s^2, ANGLE_MAX cdeg
    (AC_AttitudeControl.cpp, Copter Parameters.cpp)."""
    lim = limits_from_params(AP, {"ATC_RATE_R_MAX": 0.0, "ATC_RATE_P_MAX": 180.0,
                                  "ATC_RATE_Y_MAX": 90.0, "ATC_ACCEL_R_MAX": 110000.0,
                                  "ATC_ACCEL_P_MAX": 0.0, "ATC_ACCEL_Y_MAX": 27000.0,
                                  "ANGLE_MAX": 3000.0, "MOT_THST_HOVER": 0.39,
                                  "GUID_OPTIONS": 8.0})
    assert lim.rate_max_rad_s[0] == math.inf
    assert lim.rate_max_rad_s[1:] == pytest.approx((math.pi, math.pi / 2))
    assert lim.accel_max_rad_s2[0] == pytest.approx(1100 * DEG)
    assert lim.accel_max_rad_s2[1] == math.inf
    assert lim.accel_max_rad_s2[2] == pytest.approx(270 * DEG)
    assert lim.tilt_max_rad == pytest.approx(30 * DEG)
    assert lim.hover_throttle == 0.39 and lim.guid_options == 8
    assert lim.thrust_range == (0.0, 1.0)


def test_arducopter_4_7_names_in_degrees_win_over_the_old_ones():
    """4.7 renamed ATC_ACCEL_R_MAX (cdeg/s^2) to ATC_ACC_R_MAX (deg/s^2) and ANGLE_MAX
    (cdeg) to ATC_ANGLE_MAX (deg)."""
    lim = limits_from_params(AP, {"ATC_ACC_R_MAX": 1100.0, "ATC_ACCEL_R_MAX": 50000.0,
                                  "ATC_ANGLE_MAX": 25.0, "ANGLE_MAX": 4500.0})
    assert lim.accel_max_rad_s2[0] == pytest.approx(1100 * DEG)
    assert lim.tilt_max_rad == pytest.approx(25 * DEG)
    assert lim.sources["accel_r"] == "ATC_ACC_R_MAX" and lim.sources["tilt"] == "ATC_ANGLE_MAX"


def test_px4_limits_and_the_thrust_floor_without_airmode():
    p = {"MC_ROLLRATE_MAX": 220.0, "MC_PITCHRATE_MAX": 220.0, "MC_YAWRATE_MAX": 200.0,
         "MPC_TILTMAX_AIR": 45.0, "MPC_THR_HOVER": 0.5, "MPC_THR_MIN": 0.12,
         "MPC_THR_MAX": 0.9, "MC_AIRMODE": 0.0}
    lim = limits_from_params(PX4, p)
    assert lim.rate_max_rad_s == pytest.approx((220 * DEG, 220 * DEG, 200 * DEG))
    assert lim.accel_max_rad_s2 == (math.inf,) * 3 and lim.tilt_max_rad == pytest.approx(
        math.pi / 4)
    assert lim.thrust_range == (0.12, 0.9) and lim.hover_throttle == 0.5
    # with airmode the allocator keeps torque at zero thrust: no floor
    assert limits_from_params(PX4, {**p, "MC_AIRMODE": 1.0}).thrust_range == (0.0, 1.0)


# ------------------------------------------------------------------------------ thrust scale
def _vehicle(mass: float = 1.32):
    return params.VehicleParams(**{**params.load_vehicle().__dict__, "mass_kg": mass})


def test_thrust_scale_puts_the_weight_at_the_autopilots_hover_throttle_and_warns():
    v = _vehicle()  # the Pelican: m g / T_max = 0.263
    own = v.mass_kg * v.gravity_m_s2 / v.max_thrust_n
    sc = thrust_scale(v, Limits(hover_throttle=0.39, sources={"hover": "MOT_THST_HOVER"}))
    assert v.mass_kg * v.gravity_m_s2 / sc.full_scale_n == pytest.approx(0.39, abs=1e-12)
    assert sc.source == "MOT_THST_HOVER" and sc.vehicle_hover_throttle == pytest.approx(own)
    assert sc.warning is not None and "MOT_THST_HOVER" in sc.warning and "-33%" in sc.warning
    near = thrust_scale(v, Limits(hover_throttle=own * 1.1, sources={"hover": "MPC_THR_HOVER"}))
    assert near.warning is None and near.source == "MPC_THR_HOVER"  # 10 %: used, no warning
    same = thrust_scale(v, Limits(hover_throttle=round(own, 4),
                                  sources={"hover": "MPC_THR_HOVER"}))
    assert same.full_scale_n == v.max_thrust_n  # the parameter's rounding: the file's own
    assert thrust_scale(v, Limits()).full_scale_n == v.max_thrust_n


def test_rate_surface_delta_keeps_the_slope_at_the_autopilots_attitude_gain():
    """slope of -c sig(e) at 0 = c / sqrt(delta): the paper's c = 5, delta 0.01 gives 50 /s;
    against MC_ROLL_P 6.5 delta becomes (5 / 6.5)^2 and the slope 6.5 /s."""
    from smc_offboard.control.surfaces import SecondOrderSurface

    d = rate_surface_delta(5.0, 0.01, 6.5)
    assert d == pytest.approx((5.0 / 6.5) ** 2)
    s = SecondOrderSurface(5.0, d)
    assert -s.manifold_rate(1e-6) / 1e-6 == pytest.approx(6.5, rel=1e-6)
    assert rate_surface_delta(5.0, 1.0, 6.5) == 1.0  # already gentler: unchanged
    assert rate_surface_delta(5.0, 0.01, math.inf) == 0.01  # gain not read: unchanged


# ------------------------------------------------------------------------------ commands
def test_rate_limiter_clips_each_axis_and_slews_at_the_acceleration_limit():
    lim = RateLimiter(Limits(rate_max_rad_s=(1.0, 2.0, math.inf),
                             accel_max_rad_s2=(10.0, math.inf, 5.0)))
    assert lim((3.0, -3.0, 7.0), 0.01) == (1.0, -2.0, 7.0)  # first step: no slew reference
    out = lim((-1.0, 0.5, -7.0), 0.01)
    assert out == pytest.approx((1.0 - 0.1, 0.5, 7.0 - 0.05))
    assert lim.limited_steps == 2 and lim.steps == 2
    lim.reset()
    assert lim((0.0, 0.0, 0.0), 0.01) == (0.0, 0.0, 0.0)


def test_tilt_limit_scales_roll_and_pitch_together_to_the_limit():
    phi, th = limit_tilt(0.6, -0.3, 30 * DEG)
    assert math.acos(math.cos(phi) * math.cos(th)) == pytest.approx(30 * DEG, abs=1e-9)
    assert phi / th == pytest.approx(-2.0)
    assert limit_tilt(0.1, 0.2, 30 * DEG) == (0.1, 0.2)


# ------------------------------------------------------------------------------ PARAM protocol
def _param_value(name: str, value: float, ptype: int, bytewise: bool):
    m = mavlink.MAVLink(None)
    msg = mavlink.MAVLink_param_value_message(*param_value_args(name, value, ptype, bytewise))
    return m.parse_char(msg.pack(m))


def test_param_client_decodes_px4_bytewise_and_ardupilot_cast_integers():
    sent: list = []
    clock = [0.0]
    px4 = ParamClient(sent.append, lambda: clock[0], (1, 1), bytewise=True)
    px4.read(["MC_AIRMODE", "MPC_THR_HOVER"])
    px4.poll()
    assert [m.get_type() for m in sent] == ["PARAM_REQUEST_READ"] * 2
    assert sent[0].param_index == -1 and sent[0].param_id == "MC_AIRMODE"
    px4.on_param_value(_param_value("MC_AIRMODE", 2, INT32, bytewise=True))
    px4.on_param_value(_param_value("MPC_THR_HOVER", 0.5, REAL32, bytewise=True))
    assert px4.values == {"MC_AIRMODE": 2.0, "MPC_THR_HOVER": 0.5} and not px4.busy()
    ap = ParamClient(sent.append, lambda: clock[0], (1, 1), bytewise=False)
    ap.on_param_value(_param_value("GUID_OPTIONS", 8, INT32, bytewise=False))
    assert ap.values["GUID_OPTIONS"] == 8.0


def test_param_client_gives_up_on_an_unknown_name_after_its_retries():
    sent: list = []
    clock = [0.0]
    c = ParamClient(sent.append, lambda: clock[0], (1, 1), bytewise=False)
    c.read(["NO_SUCH"])
    while c.busy():
        c.poll()
        clock[0] += 0.1
    assert len(sent) == RETRIES + 1 and c.missing == {"NO_SUCH"}


def test_param_set_is_confirmed_only_by_the_echoed_value():
    sent: list = []
    clock = [0.0]
    c = ParamClient(sent.append, lambda: clock[0], (1, 1), bytewise=True)
    c.set("GUID_OPTIONS", 8.0, INT32)
    c.poll()
    assert sent[0].get_type() == "PARAM_SET"
    assert struct.unpack("<i", struct.pack("<f", sent[0].param_value))[0] == 8  # PX4 bytewise
    c.on_param_value(_param_value("GUID_OPTIONS", 0, INT32, bytewise=True))  # stale value
    assert c.setting("GUID_OPTIONS")
    c.on_param_value(_param_value("GUID_OPTIONS", 8, INT32, bytewise=True))
    assert not c.setting("GUID_OPTIONS")


# ------------------------------------------------------------------------------ flights
def _free_udp_port() -> int:
    listener = mavutil.mavlink_connection("udpin:127.0.0.1:0")
    port = listener.port.getsockname()[1]
    listener.close()
    return port


def _fly(tmp_path: Path, kind: str, *args: str, **fake) -> tuple[int, FakeAutopilot]:
    port = _free_udp_port()
    table = dict(ARDUCOPTER_PARAMS if kind == "ardupilot" else PX4_PARAMS)
    table.update(fake.pop("params", {}))
    ap = FakeAutopilot(port, kind, table, **fake)
    ap.start()
    try:
        rc = main(["--connect", f"udpin:127.0.0.1:{port}", "--rate", "50",
                   "--telemetry-timeout", "0.5", "--quiet", "--no-figures",
                   "--controller", "sosmc", "--out", str(tmp_path), *args])
    finally:
        ap.stop = True
        ap.join(5)
    return rc, ap


def _commands(ap: FakeAutopilot, command: int) -> list[tuple[float, tuple]]:
    return [(t, d) for t, what, d in ap.events if what == "COMMAND" and d[0] == command]


def _log(tmp_path: Path) -> tuple[list[str], list[dict]]:
    """The log's STATUSTEXTs (MAVLink 2 chunks joined) and SMC rows."""
    texts: list[str] = []
    rows = []
    for _, msg in link.LogStream(tmp_path / "flight.tlog"):
        if msg.get_type() == "STATUSTEXT":
            if msg.id and msg.chunk_seq:
                texts[-1] += link.statustext_str(msg)
            else:
                texts.append(link.statustext_str(msg))
        v = link.smc_values(msg)
        if v is not None:
            rows.append(v)
    return texts, rows


@pytest.mark.loopback
def test_ardupilot_without_guid_options_bit_3_is_refused_naming_the_parameter(tmp_path,
                                                                               capsys):
    """GIVEN ArduCopter with GUID_OPTIONS 0 (thrust = climb rate) WHEN asked to fly rates THEN
    one line names GUID_OPTIONS and its fix, exit 2, nothing armed or streamed."""
    rc, ap = _fly(tmp_path, "ardupilot", "--output", "rates")
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and "GUID_OPTIONS = 0 has no bit 3" in err[0]
    assert "--set-guid-options" in err[0]
    assert not _commands(ap, ARM) and not ap.setpoints and not ap.param_sets


@pytest.mark.loopback
def test_ardupilot_waits_for_the_ekf_sets_and_restores_guid_options(tmp_path, capsys):
    """GIVEN ArduCopter whose EKF has no origin for 4 s and refuses arming until 7 s, with
    GUID_OPTIONS 0, MOT_THST_HOVER 0.31, ATC_RATE_R/P_MAX 90 deg/s, ATC_ACCEL_R/P_MAX 360 deg/s^2
    WHEN flown with --set-guid-options THEN: GUID_OPTIONS is set to 8 and restored to 0 after the
    flight (here ended by lost telemetry); the wait is said on stderr and in the log; GUIDED is
    asked before arming and only once the estimate is there; a refused arming is retried; the
    vehicle file's hover 0.263 against 0.31 is one warning (-15 %, within the 20 % the checks
    refuse beyond); the rates on the wire stay within
    ATC_RATE_*_MAX and change no faster than ATC_ACCEL_*_MAX."""
    rc, ap = _fly(tmp_path, "ardupilot", "--output", "rates", "--set-guid-options",
                  origin_after_s=4.0, arm_after_s=7.0)
    err = capsys.readouterr().err
    assert rc == 3, err  # the fake went silent after arming
    assert ap.param_sets[0] == ("GUID_OPTIONS", 8.0) and ap.param_sets[-1] == (
        "GUID_OPTIONS", 0.0)
    assert ap.params["GUID_OPTIONS"] == (0.0, INT32)
    assert "waiting for the autopilot's position estimate" in err
    assert "GUID_OPTIONS restored to 0" in err
    warnings = [ln for ln in err.splitlines() if "warning:" in ln]
    assert len(warnings) == 1 and "MOT_THST_HOVER = 0.310" in warnings[0]
    modes, arms = _commands(ap, SET_MODE), _commands(ap, ARM)
    guided = [t for t, d in modes if d[2] == GUIDED]
    assert guided and arms and guided[0] < arms[0][0]
    assert guided[0] >= 4.0 and len(arms) >= 2  # refused at first, retried
    armed = [t for t, what, _ in ap.events if what == "ARMED"]
    assert armed and armed[0] >= 7.0
    texts, _ = _log(tmp_path)
    assert any(t.startswith("SMC: waiting for the autopilot's position estimate") for t in texts)
    assert any("SMC warning:" in t and "MOT_THST_HOVER" in t for t in texts)
    rates = [(m.time_boot_ms, m.body_roll_rate, m.body_pitch_rate) for m in ap.setpoints
             if m.get_type() == "SET_ATTITUDE_TARGET" and m.type_mask == 128]
    assert len(rates) > 20
    lim = 90 * DEG * (1 + 1e-6)
    assert all(abs(p) <= lim and abs(q) <= lim for _, p, q in rates)
    for (t0, p0, q0), (t1, p1, q1) in zip(rates, rates[1:], strict=False):
        step = 360 * DEG * max(t1 - t0, 0) / 1000.0 + 1e-5
        assert abs(p1 - p0) <= step and abs(q1 - q0) <= step


@pytest.mark.loopback
def test_px4_1_15_switches_to_offboard_first_and_anchors_at_the_take_off_point(tmp_path,
                                                                               capsys):
    """GIVEN PX4 1.15 whose local origin is 1.9 m above the ground (the vehicle at NED
    (0.2, 0.3, 1.9)), facing north, which refuses arming in POSCTL and in OFFBOARD without
    setpoints WHEN flown with rates THEN OFFBOARD is asked first and arming only in it (never
    refused); the scenario's origin is the take-off point (the log says where; the controller
    sees z = 0 on the ground, and the take-off reference waits 0.5 m above a vehicle that does
    not climb); rates stay within MC_*RATE_MAX; thrust never below MPC_THR_MIN (MC_AIRMODE 0)."""
    rc, ap = _fly(tmp_path, "px4", "--output", "rates", ground_ned=(0.2, 0.3, 1.9),
                  yaw_ned=0.0, silent_after_s=3.0)
    err = capsys.readouterr().err
    assert rc == 3, err
    modes, arms = _commands(ap, SET_MODE), _commands(ap, ARM)
    assert modes and modes[0][1][1] == 1 and modes[0][1][2] == 6  # OFFBOARD
    assert arms and modes[0][0] < arms[0][0] and len(arms) == 1  # armed at the first try
    assert [m for _, what, m in ap.events if what == "ARMED"] == [PX4_OFFBOARD]
    texts, rows = _log(tmp_path)
    assert "SMC: take-off point (local ENU) 0.300 0.200 -1.900 m" in texts
    takeoff = [r for r in rows if r["phase"] == 0.0]
    assert len(takeoff) > 50
    assert all(abs(r["z"]) < 1e-6 and abs(r["x"]) < 1e-6 for r in takeoff)
    assert max(r["z_ref"] for r in takeoff) <= 0.5 + 0.02  # it waits for the vehicle
    sent = [m for m in ap.setpoints if m.get_type() == "SET_ATTITUDE_TARGET"
            and m.type_mask == 128]
    lim = (30 * DEG, 30 * DEG, 20 * DEG)
    for m in sent:
        for w, w_max in zip((m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate), lim,
                            strict=True):
            assert abs(w) <= w_max * (1 + 1e-6)
    assert "rates: the manifold's slope kept within what the autopilot's rate input follows" in err
    # facing north with the scenario's yaw east: a vehicle that has
    # not climbed is asked neither to move nor to turn (the take-off climbs first)
    assert all(abs(r["x_ref"]) < 1e-9 and abs(r["y_ref"]) < 1e-9 for r in takeoff)
    assert all(r["psi_ref"] == pytest.approx(math.pi / 2, abs=1e-6) for r in takeoff)
    assert max(abs(m.body_yaw_rate) for m in sent) < 1 * DEG
    assert min(m.thrust for m in sent) >= 0.12 - 1e-7


# ------------------------------------------------------------------------------ CLI
@pytest.mark.parametrize("argv, says", [
    (["--autopilot", "ardupilot"], "need --sitl"),
    (["--px4-version", "1.15"], "need --sitl"),
    (["--sitl", "--autopilot", "ardupilot", "--px4-version", "1.15"], "for --autopilot px4"),
    (["--ekf-timeout", "0"], "--ekf-timeout must be > 0 s"),
    (["--vehicle", "no-such-vehicle"], "no-such-vehicle"),
])
def test_bad_autopilot_options_exit_2_with_one_line(capsys, tmp_path, argv, says):
    assert main([*argv, "--quiet", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0], err
    assert not (tmp_path / "o").exists()


def test_the_sitl_child_plays_the_autopilot_and_vehicle_asked_for(monkeypatch):
    """--autopilot ardupilot: the SITL serves TCP on the port given (ArduPilot's SERIAL0);
    --vehicle and --px4-version are passed on; without them the command line is as before."""
    from smc_offboard.cli import offboard as cli

    started: list[list[str]] = []
    monkeypatch.setattr(cli.subprocess, "Popen", lambda cmd, **kw: started.append(cmd))
    p = cli.build_parser()
    cli._start_sitl(p.parse_args(["--sitl", "--autopilot", "ardupilot", "--vehicle",
                                  "ardupilot-quad"]), 5999, 1000.0)
    cli._start_sitl(p.parse_args(["--sitl", "--px4-version", "1.15"]), 14999, 1000.0)
    cli._start_sitl(p.parse_args(["--sitl"]), 14999, 1000.0)
    ap, px4, plain = started
    assert ap[ap.index("--autopilot") + 1] == "ardupilot" and ap[ap.index("--tcp") + 1] == "5999"
    assert ap[ap.index("--vehicle") + 1] == "ardupilot-quad" and "--api-remote" not in ap
    assert px4[px4.index("--px4-version") + 1] == "1.15"
    assert px4[px4.index("--api-remote") + 1] == "127.0.0.1:14999"
    assert not {"--autopilot", "--vehicle", "--px4-version", "--tcp"} & set(plain)
