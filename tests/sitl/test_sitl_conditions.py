"""Realistic conditions in the SITL (``--conditions``): the estimate the autopilot flies on and
streams, the link's latency / jitter / loss in simulated time, ground truth in
HIL_STATE_QUATERNION. Loopback tests parse what the SITL sends with pymavlink; the in-process
ones drive :class:`~smc_sitl.server.Sitl` without links."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from sitl_client import HOVER_THROTTLE, Client, actuator_sp, mav
from smc_sitl import cli
from smc_sitl import mavlink_streams as ml
from smc_sitl.config import load_sitl
from smc_sitl.flight import AttitudeTarget
from smc_sitl.mavlink_inbound import SetpointIn
from smc_sitl.server import Sitl
from smc_sitl.setpoints import ActuatorSetpoint
from smc_sitl.telemetry import Telemetry

from smc_offboard.conditions import IDEAL, load_conditions
from smc_offboard.core import frames
from smc_offboard.model.dynamics import to_vehicle_state
from smc_offboard.sim.disturbances import make_disturbance
from smc_offboard.wire import link

STEPS = 10  # 100 Hz ticks, 1 kHz plant
TICK_US = STEPS * 1000
HIL = mav.MAVLINK_MSG_ID_HIL_STATE_QUATERNION


def _condition(tmp_path: Path, name: str, text: str) -> str:
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    return str(path)


class Ticks:
    """Drive a lockstep SITL one setpoint at a time; the tick ends with HIL_STATE_QUATERNION
    (the truth, never lost); every message of the tick is kept by type (several: a list)."""

    def __init__(self, client: Client, streams=("ATTITUDE", "LOCAL_POSITION_NED")) -> None:
        self.c = client
        for name in (*streams, "HIL_STATE_QUATERNION"):
            mid = getattr(mav, f"MAVLINK_MSG_ID_{name}")
            assert client.set_interval(mid, TICK_US) == mav.MAV_RESULT_ACCEPTED
        # the streams are due at once: the first setpoint's steps send two groups (1st step,
        # 10th step); read both so that each later setpoint answers with its own tick
        self.c.send(actuator_sp())
        self._group()
        self._group()

    def _group(self) -> dict[str, list]:
        got: dict[str, list] = {}
        while True:
            m = self.c.recv(["ATTITUDE", "LOCAL_POSITION_NED", "HIL_STATE_QUATERNION"], 5.0)
            assert m is not None, "lockstep SITL stopped answering"
            got.setdefault(m.get_type(), []).append(m)
            if m.get_type() == "HIL_STATE_QUATERNION":
                return got

    def fly(self, n: int, make_sp) -> list[dict[str, list]]:
        out = []
        for i in range(n):
            self.c.send(make_sp(i))
            out.append(self._group())
        return out


HOME = ((47.397742, 8.545594, 488.0), (0.0, 0.0, 0.0))  # SIM_HOME_*, params/sitl.yaml


def _truth_ned(m) -> tuple[float, float, float]:
    _, pos, _, _, _ = link.hil_state_enu(m, HOME)
    return frames.enu_to_ned(pos)


# ------------------------------------------------------------------------------ loopback
@pytest.mark.loopback
def test_noisy_estimate_in_local_position_smooth_truth_in_hil_state(start_sitl, tmp_path):
    """GIVEN an estimate with 0.2 m position noise and the vehicle resting at the origin WHEN
    300 ticks are read THEN LOCAL_POSITION_NED scatters with sigma 0.2 m per axis while
    HIL_STATE_QUATERNION stays on the origin (the true state, to its 1 cm resolution)."""
    c = _condition(tmp_path, "noisy", "estimate: {pos_sigma_m: [0.2, 0.2, 0.2]}\n")
    s = start_sitl("--lockstep", "--lockstep-steps", str(STEPS), "--conditions", c)
    ticks = Ticks(s.api).fly(300, lambda i: actuator_sp())
    lpn = np.array([(m.x, m.y, m.z) for t in ticks for m in t["LOCAL_POSITION_NED"]])
    truth = np.array([_truth_ned(t["HIL_STATE_QUATERNION"][0]) for t in ticks])
    assert len(lpn) == 300
    np.testing.assert_allclose(lpn.std(axis=0), 0.2, rtol=0.15)
    assert np.abs(truth).max() <= 0.5 * link.HIL_LAT_RESOLUTION_M
    att = [m for t in ticks for m in t["ATTITUDE"]]
    assert all(m.roll == 0.0 and m.pitch == 0.0 for m in att)  # no attitude noise configured


@pytest.mark.loopback
def test_telemetry_is_the_sample_of_latency_ago_and_stamped_with_its_time(start_sitl, tmp_path):
    """GIVEN a 20 ms telemetry latency WHEN the vehicle climbs THEN every LOCAL_POSITION_NED
    and ATTITUDE is stamped 20 ms before the SITL's clock (HIL_STATE_QUATERNION's time) and
    carries the state of then: the truth of two ticks before."""
    c = _condition(tmp_path, "late", "link: {telemetry_latency_s: 0.02}\n")
    s = start_sitl("--lockstep", "--lockstep-steps", str(STEPS), "--conditions", c)
    tk = Ticks(s.api)
    tk.fly(110, lambda i: actuator_sp())
    assert s.api.set_mode(6) == mav.MAV_RESULT_ACCEPTED
    assert s.api.arm() == mav.MAV_RESULT_ACCEPTED
    ticks = tk.fly(60, lambda i: actuator_sp(throttle=1.3 * HOVER_THROTTLE))
    for k, t in enumerate(ticks):
        now_us = t["HIL_STATE_QUATERNION"][0].time_usec
        for m in t["LOCAL_POSITION_NED"] + t["ATTITUDE"]:
            assert now_us - 1000 * m.time_boot_ms == 20_000
        if k >= 2:
            then = _truth_ned(ticks[k - 2]["HIL_STATE_QUATERNION"][0])
            assert t["LOCAL_POSITION_NED"][0].z == pytest.approx(then[2], abs=1e-3)
    assert ticks[-1]["LOCAL_POSITION_NED"][0].z < -0.2  # it did climb


@pytest.mark.loopback
def test_telemetry_jitter_spreads_the_sample_age(start_sitl, tmp_path):
    """GIVEN 10 ms latency + U(0, 10 ms) jitter THEN the sample age is within [10, 21] ms (the
    plant's 1 ms grid), one age per tick for all messages, and it varies. (Right after boot
    the oldest sample there is goes out.)"""
    c = _condition(tmp_path, "jitter", "link: {telemetry_latency_s: 0.01, "
                                       "telemetry_jitter_s: 0.01}\n")
    s = start_sitl("--lockstep", "--lockstep-steps", str(STEPS), "--conditions", c)
    ages = []
    for t in Ticks(s.api).fly(200, lambda i: actuator_sp())[2:]:  # after 20 ms of history
        now_us = t["HIL_STATE_QUATERNION"][0].time_usec
        tick = {now_us - 1000 * m.time_boot_ms for m in t["LOCAL_POSITION_NED"] + t["ATTITUDE"]}
        assert len(tick) == 1
        ages += tick
    assert 10_000 <= min(ages) and max(ages) <= 21_000
    assert np.mean(ages) == pytest.approx(15_500, abs=1000)
    assert len(set(ages)) >= 8


@pytest.mark.loopback
def test_a_setpoint_takes_effect_after_the_setpoint_latency(start_sitl, tmp_path):
    """GIVEN a 50 ms setpoint latency, armed in OFFBOARD on the ground with zero throttle WHEN
    a climb throttle is sent THEN the vehicle stays on the ground for the five 10 ms ticks that
    follow and climbs in the sixth (the lockstep clock still advances with each setpoint)."""
    c = _condition(tmp_path, "slow_up", "link: {setpoint_latency_s: 0.05}\n")
    s = start_sitl("--lockstep", "--lockstep-steps", str(STEPS), "--conditions", c)
    tk = Ticks(s.api)
    tk.fly(110, lambda i: actuator_sp())
    assert s.api.set_mode(6) == mav.MAV_RESULT_ACCEPTED
    assert s.api.arm() == mav.MAV_RESULT_ACCEPTED
    tk.fly(20, lambda i: actuator_sp())
    ticks = tk.fly(8, lambda i: actuator_sp(throttle=1.5 * HOVER_THROTTLE))
    vz = [t["LOCAL_POSITION_NED"][0].vz for t in ticks]
    assert vz[:5] == [0.0] * 5, vz
    assert vz[5] < 0.0 and vz[7] < vz[5], vz


@pytest.mark.loopback
def test_telemetry_loss_drops_about_the_configured_fraction(start_sitl, tmp_path):
    """GIVEN 20 % loss WHEN 1000 ticks of ATTITUDE + LOCAL_POSITION_NED are due THEN about 20 %
    of them do not arrive (+-3 sigma), each leaving a gap in the sequence numbers; the ground
    truth is never lost and the lockstep clock keeps going."""
    c = _condition(tmp_path, "lossy", "link: {loss_fraction: 0.2}\n")
    s = start_sitl("--lockstep", "--lockstep-steps", str(STEPS), "--conditions", c)
    tk = Ticks(s.api)
    ticks = tk.fly(1000, lambda i: actuator_sp())
    due = 2 * len(ticks)
    got = sum(len(t.get("LOCAL_POSITION_NED", [])) + len(t.get("ATTITUDE", [])) for t in ticks)
    lost = (due - got) / due
    assert lost == pytest.approx(0.2, abs=3 * math.sqrt(0.2 * 0.8 / due))
    # mavutil counts sequence gaps over every message of the link (other streams lose too)
    assert s.api.conn.mav_loss >= due - got
    times = [t["HIL_STATE_QUATERNION"][0].time_usec for t in ticks]
    assert np.all(np.diff(times) == TICK_US)


def test_unknown_conditions_exit_2_with_one_line():
    p = subprocess.run([sys.executable, "-m", "smc_sitl.cli", "--conditions", "nosuch"],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "unknown conditions 'nosuch'" in lines[0] and "windy" in lines[0]


def test_a_bad_condition_file_names_the_file_and_the_key(tmp_path, capsys):
    bad = _condition(tmp_path, "bad", "link: {telemetry_latency_s: -1}\n")
    assert cli.main(["--conditions", bad]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.yaml" in err[0] and "link.telemetry_latency_s" in err[0]


# ------------------------------------------------------------------------------ in-process
def _sitl(vehicle, conditions=IDEAL, airborne=False) -> Sitl:
    cfg = load_sitl()
    x0 = (0.0, 0.0, 1.0) + (0.0,) * 9 if airborne else (0.0,) * 12
    return Sitl(cfg, vehicle, vehicle, make_disturbance(()), [], x0, airborne=airborne,
                conditions=conditions)


def _capture_states(sitl: Sitl) -> list:
    seen = []
    update = sitl.flight.update

    def spy(mode, armed, s, sp, dt, landed):
        seen.append((s, sitl.plant.state(s.t_s), landed, sitl.plant.on_ground))
        return update(mode, armed, s, sp, dt, landed)

    sitl.flight.update = spy  # type: ignore[method-assign]
    return seen


def test_ideal_conditions_give_the_inner_loops_and_telemetry_the_true_state(vehicle):
    sitl = _sitl(vehicle)
    seen = _capture_states(sitl)
    for _ in range(20):
        sitl.step()
    assert seen and all(s == truth for s, truth, _, _ in seen)
    assert sitl.cond.ideal_edges and sitl.cond.setpoints.instant
    tel = sitl.telemetry()
    assert tel.time_boot_us == sitl.clock.t_us and tel._x is sitl.plant.x
    assert sitl.truth() is tel


def test_the_inner_loops_fly_on_the_estimate_and_the_ground_logic_on_the_truth(vehicle,
                                                                               tmp_path):
    """GIVEN 5 cm position noise on a vehicle resting on the ground THEN the state the inner
    loops get scatters with sigma 5 cm about the truth, while ``landed`` is the truth's."""
    c = load_conditions(_condition(tmp_path, "n", "estimate: {pos_sigma_m: [0.05, 0.05, "
                                                   "0.05]}\n"))
    sitl = _sitl(vehicle, c)
    seen = _capture_states(sitl)
    for _ in range(4000):
        sitl.step()
    err = np.array([np.subtract(s.pos_enu_m, truth.pos_enu_m) for s, truth, _, _ in seen])
    assert len(err) == 2000  # every SIM_CTRL_DEC = 2 plant steps
    np.testing.assert_allclose(err.std(axis=0), 0.05, rtol=0.1)
    assert all(landed and on_ground for _, _, landed, on_ground in seen)
    assert sitl.telemetry().landed_state == 1  # MAV_LANDED_STATE_ON_GROUND


def test_setpoints_are_lost_with_the_loss_fraction(vehicle, tmp_path):
    c = load_conditions(_condition(tmp_path, "l", "link: {loss_fraction: 0.1}\n"))
    sitl = _sitl(vehicle, c)
    for _ in range(5000):
        sitl._handle(None, 255, 190, SetpointIn(ActuatorSetpoint((0.0, 0.0, 0.0, 0.0))))
        sitl.step()
    line = sitl.cond.setpoints
    assert line.sent == 5000
    assert line.lost / line.sent == pytest.approx(0.1, abs=3 * math.sqrt(0.09 / 5000))


def test_the_plant_flies_the_real_vehicle_in_the_wind(vehicle):
    """GIVEN windy (5 m/s towards the east, rotor drag) WHEN hovering at hover thrust, facing
    east, held level THEN the vehicle accelerates downwind (east); ideal: it does not."""
    def drift(conditions) -> float:
        sitl = _sitl(vehicle, conditions, airborne=True)
        sitl.plant.release()
        p = sitl.plant
        p.x = (0.0, 0.0, 2.0) + (0.0,) * 9
        hover = sitl.flight.direct(ActuatorSetpoint((0.0, 0.0, 0.0, HOVER_THROTTLE)))
        for _ in range(500):
            p.step(hover)
            p.x = (*p.x[:6], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # held level
        return to_vehicle_state(0.0, p.x).vel_enu_m_s[0]

    assert drift(IDEAL) == pytest.approx(0.0, abs=1e-9)
    assert drift(load_conditions("windy")) > 0.2


def test_hil_state_quaternion_round_trip_and_units(vehicle):
    """The SITL's encoder and the offboard's decoder agree through pymavlink's packing: degE7,
    mm, cm/s, NED->FRD quaternion; acceleration 0 mG at rest."""
    x = (1.25, -0.5, 2.0, 0.3, -0.2, 0.1, 0.05, -0.02, 0.3, 0.1, -0.05, 1.0)
    target = AttitudeTarget((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)
    g = vehicle.gravity_m_s2
    t = Telemetry(1_234_000, x, (0.0, 0.0, g), (0.0,) * 4, target, 0, 0, 0, 2,
                  (12.0, 0.0, 100, 0.0), HOME[0], 0, True, wind_ned_m_s=(0.0, 5.0, 0.0))
    msg = ml.TRUTH_ENCODERS[HIL](t)
    m = mav.MAVLink(None, 1, 1)
    parsed = m.parse_buffer(msg.pack(m))[0]
    assert parsed.get_type() == "HIL_STATE_QUATERNION"
    truth = to_vehicle_state(1.234, x)
    when, pos, vel, euler, rates = link.hil_state_enu(parsed, HOME)
    assert when == pytest.approx(1.234)
    np.testing.assert_allclose(pos, truth.pos_enu_m, atol=0.6 * link.HIL_LAT_RESOLUTION_M)
    assert pos[2] == pytest.approx(2.0, abs=5e-4)
    np.testing.assert_allclose(vel, truth.vel_enu_m_s, atol=5e-3)
    np.testing.assert_allclose(euler, truth.euler_rad, atol=1e-6)
    np.testing.assert_allclose(rates, truth.rates_flu_rad_s, atol=1e-6)
    speed = math.dist(frames.enu_to_ned(truth.vel_enu_m_s), (0.0, 5.0, 0.0))
    assert parsed.true_airspeed == round(100 * speed)
    level = Telemetry(0, (0.0,) * 12, (0.0, 0.0, g), (0.0,) * 4, target, 0, 0, 0, 1,
                      (12.0, 0.0, 100, 0.0), HOME[0], 0, True)
    rest = ml.TRUTH_ENCODERS[HIL](level)
    assert abs(rest.zacc) <= 1 and rest.xacc == 0 and rest.yacc == 0
