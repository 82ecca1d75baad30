"""ArduCopter's attitude controller (sitl/smc_sitl/ardupilot_atc.py): (a) closed forms of its pieces
and behaviour with the plant inside the test, (b) identification against ArduCopter's own DataFlash
log of the shared flight (../shared/data/logs/arducopter-sitl-smc-offboard-rates-s1.bin).

The replay (b): from the take-off (first RATE.AOut > 0, 45.335 s, where ArduCopter had just
relaxed its controllers on the ground) the controller runs *pinned* to the log: each 400 Hz loop
gets the logged attitude (ANG), rates (RATE.R/P/Y), GUIA rate and thrust command, and its
attitude target is put on ANG.Des* (ArduCopter's own target) before the loop. Its rate target
must then equal RATE.RDes/PDes/YDes. At each chosen step the pinned controller is copied and runs
free with our plant (ardupilot-quad vehicle) from the logged state for 0.3 s on the logged
commands; its filtered rate response is compared with the log's R/P.

Steps (RATE.RDes/PDes moving by > 120 deg/s within 0.1 s and holding within 20 % for 0.15 s,
vehicle > 0.4 m up, |roll|, |pitch| < 50 deg: the regime the plant covers; every later step of the
flight is at the ground, inverted or with the motors at their limits): roll 46.622 s and 49.418 s,
pitch 46.737 s, 52.792 s and 59.442 s. No yaw step meets the criteria (yaw is saturated, YOut > 1,
or the vehicle is on its side whenever YDes steps), so yaw is identified through the pinned
rate-target match only. Rise time: 10 -> 90 % of the move from R at the step to RDes 0.1 s after
it; overshoot: peak beyond that level within 0.25 s, as a fraction of the move.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from smc_sitl.ardupilot_atc import (
    ArduCopterATC,
    actuator_to_thrust,
    inv_sqrt_controller,
    mix_plus,
    sqrt_controller,
    throttle_boosted,
    thrust_to_actuator,
)
from smc_sitl.plant import Plant

from smc_offboard import allocation, frames
from smc_offboard.logs.dataflash import _Index
from smc_offboard.model.dynamics import from_vehicle_state
from smc_offboard.params import ArduCopterATCGains, VehicleParams, load_ardupilot_atc, load_vehicle
from smc_offboard.types import VehicleState

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "logs"))
from smclog_helpers import SHARED_LOGS  # noqa: E402  (the shared logs' one location)

DT = 0.0025  # SCHED_LOOP_RATE 400 Hz
BIN = "arducopter-sitl-smc-offboard-rates-s1.bin"
TAKEOFF_S = 45.335
STEPS = (("R", 46.622), ("R", 49.418), ("P", 46.737), ("P", 52.792), ("P", 59.442))
#: Attitude windows compared: all but 59.442 s, where yaw is saturated (YOut 1.1) and the SITL's
#: rotational drag (~2.6 1/s, fitted; our plant has none) sets the yaw rate and so the Euler angles.
ATTITUDE_STEPS = STEPS[:4]
LEVEL: VehicleState = VehicleState(0.0, (0.0, 0.0, 5.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                                   (0.0, 0.0, 0.0))


@pytest.fixture(scope="module")
def gains() -> ArduCopterATCGains:
    return load_ardupilot_atc()


@pytest.fixture(scope="module")
def quad() -> VehicleParams:
    return load_vehicle(vehicle="ardupilot-quad")


def _v3(values: Any) -> tuple[float, float, float]:
    x, y, z = values
    return (float(x), float(y), float(z))


def hover_fraction(v: VehicleParams) -> float:
    return v.mass_kg * v.gravity_m_s2 / v.max_thrust_n


# ------------------------------------------------------------------------ (a) closed forms
def test_sqrt_controller_closed_form() -> None:
    p, a = 4.5, 6.0
    lin = a / p**2
    assert sqrt_controller(0.5 * lin, p, a, 0.0) == pytest.approx(p * 0.5 * lin)
    for e in (2.0 * lin, 0.7, 3.0):
        assert sqrt_controller(e, p, a, 0.0) == pytest.approx(math.sqrt(2 * a * (e - lin / 2)))
        assert sqrt_controller(-e, p, a, 0.0) == pytest.approx(-math.sqrt(2 * a * (e - lin / 2)))
    assert sqrt_controller(lin * (1 + 1e-9), p, a, 0.0) == pytest.approx(p * lin)  # continuous
    assert sqrt_controller(0.3, 0.0, a, 0.0) == pytest.approx(math.sqrt(2 * a * 0.3))
    assert sqrt_controller(0.3, p, 0.0, 0.0) == pytest.approx(p * 0.3)
    assert sqrt_controller(0.01, 1000.0, 0.0, DT) == pytest.approx(0.01 / DT)  # last-step clamp
    assert sqrt_controller(0.0, p, a, DT) == 0.0
    for out in (0.1, 1.0, 5.0, -3.0):
        assert sqrt_controller(inv_sqrt_controller(out, p, a), p, a, 0.0) == pytest.approx(out)


def test_thrust_curve_inverts_the_rotor_curve(gains: ArduCopterATCGains) -> None:
    e, lo, hi = gains.mot_thst_expo, gains.mot_spin_min, gains.mot_spin_max
    for t in np.linspace(0.0, 1.0, 21):
        a = thrust_to_actuator(t, e, lo, hi)
        assert lo - 1e-12 <= a <= hi + 1e-12
        assert actuator_to_thrust(a, e, lo, hi) == pytest.approx(t, abs=1e-12)
    # hover 0.39: c solves 0.65 c^2 + 0.35 c = 0.39; PWM 1000 + 1000 a
    c = (-(1 - e) + math.sqrt((1 - e) ** 2 + 4 * e * 0.39)) / (2 * e)
    assert thrust_to_actuator(0.39, e, lo, hi) == pytest.approx(lo + (hi - lo) * c)
    assert thrust_to_actuator(-0.2, e, lo, hi) == lo and thrust_to_actuator(1.5, e, lo, hi) == hi
    assert thrust_to_actuator(0.3, 0.0, lo, hi) == pytest.approx(lo + 0.3 * (hi - lo))
    # a MOT_THST_EXPO that disagrees with the rotors' curve leaves the thrust non-linear
    assert actuator_to_thrust(thrust_to_actuator(0.39, 0.3, lo, hi), e, lo, hi) < 0.39 - 0.02


def test_angle_boost_is_one_over_cos_tilt_up_to_its_limit() -> None:
    for deg in (0.0, 10.0, 30.0, 59.0):
        r = math.radians(deg)
        assert throttle_boosted(0.39, math.cos(r), r) == pytest.approx(0.39 / math.cos(r))
    for deg in np.linspace(0.0, 180.0, 181):
        r = math.radians(deg)
        assert 0.0 <= throttle_boosted(0.39, math.cos(r), r) <= 0.39 * 10.0 + 1e-12
    assert throttle_boosted(0.39, math.cos(math.radians(90.0)), math.radians(90.0)) == \
        pytest.approx(0.0, abs=1e-12)


def test_hover_at_reference_and_boosted_when_tilted(gains: ArduCopterATCGains,
                                                    quad: VehicleParams) -> None:
    hover = hover_fraction(quad)
    atc = ArduCopterATC(gains, quad)
    for _ in range(20):
        cmd = atc.update(LEVEL, DT, attitude_flu=None, rates_flu=(0.0, 0.0, 0.0),
                         throttle=hover)
    assert cmd.thrust_n == pytest.approx(quad.mass_kg * quad.gravity_m_s2, rel=1e-9)
    assert cmd.torque_flu_nm == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)
    tilt = math.radians(30.0)
    leaning = dataclasses.replace(LEVEL, euler_rad=(tilt, 0.0, 0.0))
    atc = ArduCopterATC(gains, quad)
    for _ in range(20):
        cmd = atc.update(leaning, DT, attitude_flu=frames.quat_from_euler((tilt, 0.0, 0.0)),
                         rates_flu=None, throttle=hover)
    assert cmd.thrust_n == pytest.approx(quad.mass_kg * quad.gravity_m_s2 / math.cos(tilt),
                                         rel=1e-6)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_torque_signs_follow_the_rate_command(gains: ArduCopterATCGains, quad: VehicleParams,
                                              axis: int) -> None:
    for sign in (1.0, -1.0):
        atc = ArduCopterATC(gains, quad)
        rates = tuple(sign * 0.5 if k == axis else 0.0 for k in range(3))
        for _ in range(10):
            cmd = atc.update(LEVEL, DT, attitude_flu=None, rates_flu=rates,  # type: ignore
                             throttle=hover_fraction(quad))
        assert cmd.torque_flu_nm[axis] * sign > 0.0
        others = [abs(cmd.torque_flu_nm[k]) for k in range(3) if k != axis]
        assert max(others) < 1e-9


def test_rate_input_is_slewed_by_accel_max_and_not_by_rate_max(gains: ArduCopterATCGains,
                                                               quad: VehicleParams) -> None:
    g = dataclasses.replace(gains, rate_r_max_degs=90.0, rate_p_max_degs=90.0,
                            rate_y_max_degs=60.0)
    atc = ArduCopterATC(g, quad)
    acc = atc.accel_max_rad_s2
    rng = np.random.default_rng(3)
    prev = (0.0, 0.0, 0.0)
    cmd = (5.0, -5.0, 3.0)
    for k in range(600):
        if k % 40 == 0:
            cmd = tuple(rng.uniform(-6.0, 6.0, 3))
        atc.update(LEVEL, DT, attitude_flu=None, rates_flu=cmd, throttle=0.39)  # type: ignore
        now = atc.shaped_rate_flu
        for i in range(3):
            assert abs(now[i] - prev[i]) <= acc[i] * DT * (1 + 1e-9)
        prev = now
    # held long enough, the shaped rate reaches a command beyond ATC_RATE_R_MAX (ArduCopter's
    # input_rate_bf_roll_pitch_yaw applies no rate limit to it)
    atc = ArduCopterATC(g, quad)
    want = math.radians(300.0)
    n = math.ceil(want / (acc[0] * DT)) + 1
    for _ in range(n):
        atc.update(LEVEL, DT, attitude_flu=None, rates_flu=(want, 0.0, 0.0), throttle=0.39)
    assert atc.shaped_rate_flu[0] == pytest.approx(want)


def test_attitude_input_respects_rate_and_accel_max(gains: ArduCopterATCGains,
                                                    quad: VehicleParams) -> None:
    g = dataclasses.replace(gains, rate_r_max_degs=90.0, rate_p_max_degs=90.0,
                            rate_y_max_degs=45.0)
    atc = ArduCopterATC(g, quad)
    acc, rmax = atc.accel_max_rad_s2, atc.rate_max_rad_s
    target = frames.quat_from_euler((math.radians(60.0), math.radians(-40.0), 1.5))
    prev = (0.0, 0.0, 0.0)
    peak = 0.0
    for _ in range(800):
        atc.update(LEVEL, DT, attitude_flu=target, rates_flu=(3.0, 3.0, 3.0), throttle=0.39)
        now = atc.shaped_rate_flu
        peak = max(peak, abs(now[0]) / rmax[0])
        for i in range(3):  # input_shaping_angle holds each axis to its ATC_RATE_*_MAX
            assert abs(now[i]) <= rmax[i] + 1e-9
            assert abs(now[i] - prev[i]) <= acc[i] * DT * (1 + 1e-9)
        prev = now
    assert peak > 0.99  # the limit was reached


def test_zero_throttle_keeps_the_mix_share_of_hover_for_attitude() -> None:
    """At zero throttle the mixer may use mix x hover = 0.5 x 0.39 = 0.195 of collective
    (MOTB.ThrAvMx 0.195 in the shared log), so a roll demand of 0.5 is scaled to 0.78."""
    avg_max = 0.5 * 0.39
    motors, lim = mix_plus(0.5, 0.0, 0.0, 0.0, avg_max, 200.0)
    scale = avg_max / 0.25
    assert motors == pytest.approx((0.0, 2 * 0.25 * scale, avg_max, avg_max))
    assert lim.roll and lim.pitch
    motors, lim = mix_plus(0.2, 0.0, 0.0, 0.39, 0.39, 200.0)  # room: unscaled, collective kept
    assert motors == pytest.approx((0.29, 0.49, 0.39, 0.39)) and not lim.roll


def test_closed_loop_attitude_step_converges(gains: ArduCopterATCGains,
                                             quad: VehicleParams) -> None:
    x0 = list(from_vehicle_state(LEVEL))
    plant = Plant(quad, lambda t: None, DT / 3, tuple(x0), airborne=True)
    plant.release()
    atc = ArduCopterATC(gains, quad)
    goal = (math.radians(20.0), math.radians(-10.0), 0.5)
    target = frames.quat_from_euler(goal)
    peak = 0.0
    for k in range(800):  # 2 s
        s = plant.state(k * DT)
        cmd = atc.update(s, DT, attitude_flu=target, rates_flu=None,
                         throttle=hover_fraction(quad))
        for _ in range(3):
            plant.step(cmd)
        peak = max(peak, s.euler_rad[0])
    final = plant.state(2.0).euler_rad
    assert final == pytest.approx(goal, abs=math.radians(1.0))
    assert peak < goal[0] + math.radians(4.0)


def test_bad_input_is_refused(gains: ArduCopterATCGains, quad: VehicleParams) -> None:
    atc = ArduCopterATC(gains, quad)
    with pytest.raises(ValueError, match="bad input"):
        atc.update(LEVEL, DT, attitude_flu=None, rates_flu=(math.nan, 0.0, 0.0), throttle=0.3)
    with pytest.raises(ValueError, match="bad input"):
        atc.update(LEVEL, 0.0, attitude_flu=None, rates_flu=None, throttle=0.3)


# ------------------------------------------------------------------- (b) the shared flight
@pytest.fixture(scope="module")
def flight() -> dict[str, dict[str, np.ndarray]]:
    path = SHARED_LOGS / BIN
    if not path.is_file():
        pytest.fail(f"the shared ArduCopter log is missing: expected {path}")
    ix = _Index(path, None)
    try:
        return {n: ix.decode(n) for n in ("RATE", "ANG", "GUIA", "CTUN", "SIM2")}  # type: ignore
    finally:
        ix.close()


class _Log:
    """Indexed views of the log: state, command and target at RATE sample i."""

    def __init__(self, L: dict[str, dict[str, np.ndarray]]) -> None:
        self.R, self.A, self.G, self.C, self.S = (L[n] for n in ("RATE", "ANG", "GUIA", "CTUN",
                                                                 "SIM2"))
        self.t = self.R["TimeUS"] * 1e-6
        assert np.array_equal(self.A["TimeUS"], self.R["TimeUS"])  # ANG and RATE: same loop
        self.tg, self.tc, self.ts = (x["TimeUS"] * 1e-6 for x in (self.G, self.C, self.S))

    def quat(self, i: int, prefix: str = "") -> Any:
        e = _v3(math.radians(float(self.A[prefix + k][i])) for k in ("Roll", "Pitch", "Yaw"))
        return frames.quat_ned_to_enu(frames.quat_from_euler(e))

    def state(self, i: int) -> VehicleState:
        t = float(self.t[i])
        w = frames.frd_to_flu(_v3(math.radians(float(self.R[k][i])) for k in "RPY"))
        k = min(int(np.searchsorted(self.ts, t)), len(self.ts) - 1)
        vel = frames.ned_to_enu(_v3(self.S[c][k] for c in ("VN", "VE", "VD")))
        alt = float(np.interp(t, self.tc, self.C["Alt"]))
        return VehicleState(t, (0.0, 0.0, alt), vel, frames.euler_from_quat(self.quat(i)), w)

    def command(self, i: int) -> tuple[Any, float]:
        j = int(np.searchsorted(self.tg, self.t[i], side="right")) - 1
        rates = frames.frd_to_flu(_v3(math.radians(float(self.G[k][j]))
                                      for k in ("RollRt", "PitchRt", "YawRt")))
        return rates, float(self.G["Thrust"][j])


def _step_metrics(t: np.ndarray, y: np.ndarray, y0: float, yf: float, ts: float) -> tuple[
        float, float]:
    m = t >= ts
    z, tt = (y[m] - y0) / (yf - y0), t[m]

    def cross(level: float) -> float:
        k = np.flatnonzero(z >= level)
        return float(tt[k[0]]) if len(k) else math.nan

    return cross(0.9) - cross(0.1), max(0.0, float(np.max(z[tt <= ts + 0.25])) - 1.0)


@pytest.fixture(scope="module")
def replay(flight: dict[str, dict[str, np.ndarray]], gains: ArduCopterATCGains,
           quad: VehicleParams) -> dict[str, Any]:
    log = _Log(flight)
    t = log.t
    i0 = int(np.searchsorted(t, TAKEOFF_S))
    forks = {int(np.searchsorted(t, ts - 0.02)): (ax, ts) for ax, ts in STEPS}
    i_end = int(np.searchsorted(t, 67.5))  # LAND at 67.8 s
    atc = ArduCopterATC(gains, quad)
    pinned, started = [], {}
    for i in range(i0, i_end):
        if i in forks:
            started[forks[i]] = (i, copy.deepcopy(atc))
        if i > i0:
            atc.set_attitude_target(log.quat(i - 1, "Des"))
        rates, thr = log.command(i)
        atc.update(log.state(i), DT, attitude_flu=None, rates_flu=rates, throttle=thr)
        pinned.append(frames.flu_to_frd(atc.rate_target_flu))
    des = np.degrees(np.array(pinned))
    logged = np.c_[log.R["RDes"][i0:i_end], log.R["PDes"][i0:i_end], log.R["YDes"][i0:i_end]]
    results = {}
    for (ax, ts), (i1, fork) in started.items():
        s = log.state(i1)
        plant = Plant(quad, lambda _t: None, DT / 3, tuple(from_vehicle_state(s)), airborne=True)
        plant.release()
        i2 = int(np.searchsorted(t, ts + 0.3))
        col = "RP".index(ax)
        rate, ang = [], []
        for i in range(i1, i2):
            rates, thr = log.command(i)
            cmd = fork.update(plant.state(float(t[i])), DT, attitude_flu=None, rates_flu=rates,
                              throttle=thr)
            for _ in range(3):
                plant.step(cmd)
            rate.append(math.degrees(frames.flu_to_frd(fork.gyro_flu)[col]))
            ang.append(math.degrees(frames.euler_enu_to_ned(plant.state(0.0).euler_rad)[col]))
        tt = t[i1:i2]
        y_log = log.R[ax][i1:i2]
        k0, kf, ke = (int(np.searchsorted(tt, ts + d)) for d in (0.0, 0.1, 0.25))
        y0, yf = float(y_log[k0]), float(log.R[ax + "Des"][i1:i2][kf])
        a_log = log.A[("Roll", "Pitch")[col]][i1:i2]
        results[(ax, ts)] = {
            "log": _step_metrics(tt, y_log, y0, yf, ts),
            "model": _step_metrics(tt, np.array(rate), y0, yf, ts),
            "d_att_log": float(a_log[ke] - a_log[k0]),
            "d_att_model": ang[ke] - ang[k0],
        }
    return {"steps": results, "pinned": des, "logged": logged, "t": t[i0:i_end]}


def test_pinned_rate_target_is_arducopters(replay: dict[str, Any]) -> None:
    """Shaping (ATC_ACCEL_*_MAX), angle P with the sqrt controller, the yaw-error limit and the
    feed-forward rotation give ArduCopter's own RDes/PDes/YDes on the same inputs (rms over the
    whole flight from take-off to LAND; commands up to 1676 deg/s, RDes up to 607 deg/s)."""
    err = replay["pinned"] - replay["logged"]
    rms = np.sqrt(np.mean(err**2, axis=0))
    size = np.sqrt(np.mean(replay["logged"] ** 2, axis=0))
    assert np.all(size > 100.0)  # the targets really move (deg/s rms)
    assert np.all(rms < 6.0), f"rate-target rms error R/P/Y {rms} deg/s"


@pytest.mark.parametrize("step", STEPS, ids=[f"{a}{t}" for a, t in STEPS])
def test_rate_step_response_matches_the_log(replay: dict[str, Any], step: tuple[str, float]
                                            ) -> None:
    r = replay["steps"][step]
    (rise_log, os_log), (rise_model, os_model) = r["log"], r["model"]
    assert 0.03 < rise_log < 0.2  # a real step in the log, 10-90 % within the window
    assert abs(rise_model / rise_log - 1.0) <= 0.20, (rise_log, rise_model)
    assert abs(os_model - os_log) <= 0.20, (os_log, os_model)  # of the step size


@pytest.mark.parametrize("step", ATTITUDE_STEPS, ids=[f"{a}{t}" for a, t in ATTITUDE_STEPS])
def test_attitude_change_matches_the_log(replay: dict[str, Any], step: tuple[str, float]) -> None:
    r = replay["steps"][step]
    assert abs(r["d_att_log"]) > 10.0  # degrees moved in the 0.25 s after the step
    assert abs(r["d_att_model"] / r["d_att_log"] - 1.0) <= 0.20, r


def test_torque_authority_matches_the_log(flight: dict[str, dict[str, np.ndarray]],
                                          gains: ArduCopterATCGains, quad: VehicleParams) -> None:
    """Angular acceleration per unit rate-loop output: the log's least-squares fit of dR/dt on
    the previous loop's RATE.ROut (POut, YOut), the rate and a bias (full throttle, airborne,
    |roll|, |pitch| < 60 deg, outputs < 0.8: the mixer does not scale them) against the same
    through this module's mixer, thrust curve and the vehicle file's allocation. The step tests
    above are insensitive to it (the shaped ramp sets their rise time), this one is not."""
    log = _Log(flight)
    R, t = log.R, log.t
    alt = np.interp(t, log.tc, log.C["Alt"])
    sel = ((t > TAKEOFF_S) & (t < 67.5) & (alt > 0.3) & (np.abs(log.A["Roll"]) < 60)
           & (np.abs(log.A["Pitch"]) < 60) & (R["AOut"] > 0.99))
    for k in ("ROut", "POut", "YOut"):
        sel &= np.abs(R[k]) < 0.8
    assert sel.sum() > 1000
    inertia = (quad.ixx_kg_m2, quad.iyy_kg_m2, quad.izz_kg_m2)
    top = quad.omega_max_rad_s**2
    for axis, (rate, out) in enumerate((("R", "ROut"), ("P", "POut"), ("Y", "YOut"))):
        w = np.radians(R[rate])
        x = np.c_[np.roll(R[out], 1)[sel], w[sel], np.ones(sel.sum())]
        k_log = np.linalg.lstsq(x, np.gradient(w, t)[sel], rcond=None)[0][0]
        torques = []
        for u in (-0.05, 0.05):
            r, p, y = (u if k == axis else 0.0 for k in range(3))
            motors, _ = mix_plus(r, p, y, 1.0, 1.0, gains.mot_yaw_headroom)
            thrust = [actuator_to_thrust(thrust_to_actuator(m, gains.mot_thst_expo,
                                                            gains.mot_spin_min, gains.mot_spin_max),
                                         gains.frame_prop_expo, gains.mot_spin_min,
                                         gains.mot_spin_max) for m in motors]
            osq = tuple(thrust[j] * top for j in (1, 2, 0, 3))  # left, front, right, back
            tau_flu = allocation.forward(osq, quad)[1:]  # type: ignore[arg-type]
            torques.append(frames.flu_to_frd(_v3(tau_flu))[axis])
        k_model = (torques[1] - torques[0]) / 0.1 / inertia[axis]
        assert abs(k_model / k_log - 1.0) <= 0.10, (rate, k_log, k_model)
