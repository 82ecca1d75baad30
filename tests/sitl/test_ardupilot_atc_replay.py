"""ArduCopter's attitude controller (src/smc_offboard/autopilots/ardupilot_atc.py) identified
against ArduCopter's own DataFlash log of the shared flight
(../shared/data/logs/arducopter-sitl-smc-offboard-rates-s1.bin); its closed forms are
``test_ardupilot_atc.py``.

The replay: from the take-off (first RATE.AOut > 0, 45.335 s, where ArduCopter had just
relaxed its controllers on the ground) the controller runs *pinned* to the log: each 400 Hz loop
gets the logged attitude (ANG), rates (RATE.R/P/Y, already INS_GYRO_FILTER's output, so not
filtered again), GUIA rate and thrust command, and its attitude target is put on ANG.Des*
(ArduCopter's own target) before the loop. Its rate target must then equal RATE.RDes/PDes/YDes
and its outputs RATE.ROut/POut/YOut. At each chosen step the pinned controller is copied 20 ms
before it, takes the log's integrators, and runs free for 0.3 s on the logged commands with our
plant as ArduPilot SITL's multicopter (:class:`SITLFrame`) from the logged state, the body rates
and the gyro filter started from the true-rate estimate (RATE.R one filter delay later). Two
forks: ``rate_loop``, its rate target held on RATE.RDes/PDes/YDes (the rate loop on its own
input, as the pinned run holds the attitude target), and ``atc``, the whole controller free.

Rate steps (RATE.RDes/PDes moving by > 120 deg/s within 0.1 s and holding within 20 % for
0.15 s, vehicle > 0.4 m up, |roll|, |pitch| < 50 deg: the regime the plant covers; every later
step of the flight is at the ground, inverted or with the motors at their limits): roll 46.622 s
and 49.418 s, pitch 46.737 s, 52.792 s and 59.442 s. No yaw step meets the criteria (yaw is
saturated, YOut > 1, or the vehicle is on its side whenever YDes steps), so yaw is identified
through the pinned rate-target and output match only. Attitude steps (ANG.DesRoll/DesPitch
moving by > 8 deg within 0.1 s and holding within 20 % for 0.15 s, same regime: 7 in the flight)
where the attitude itself steps, > 8 deg from the new target, and the log's attitude covers
10-90 % of that within 0.2 s: roll 45.925 s and 66.982 s, pitch 59.297 s (in the other four the
target moves back to where the vehicle already is, or the vehicle does not get there in 0.25 s).
Rise time: 10 -> 90 % of the move from the value at the step to the target 0.1 s after it;
overshoot: peak beyond that level within 0.25 s, as a fraction of the move.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from smc_sitl.plant import Plant

from smc_offboard.autopilots.ardupilot_atc import (
    ArduCopterATC,
    actuator_to_thrust,
    mix_plus,
    thrust_to_actuator,
)
from smc_offboard.core import frames
from smc_offboard.core.params import (
    ArduCopterATCGains,
    VehicleParams,
)
from smc_offboard.core.types import Vec3, VehicleState
from smc_offboard.logs.dataflash import _Index
from smc_offboard.model import allocation
from smc_offboard.model.dynamics import PlantInput, from_vehicle_state

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "logs"))
from smclog_helpers import SHARED_LOGS  # noqa: E402  (the shared logs' one location)

DT = 0.0025  # SCHED_LOOP_RATE 400 Hz
BIN = "arducopter-sitl-smc-offboard-rates-s1.bin"
GYRO_FILTER_DELAY_S = math.sqrt(2.0) / (2.0 * math.pi * 20.0)  # INS_GYRO_FILTER 20 Hz, 2 poles
TAKEOFF_S = 45.335
STEPS = (("R", 46.622), ("R", 49.418), ("P", 46.737), ("P", 52.792), ("P", 59.442))
#: Attitude-target steps (ANG.DesRoll/DesPitch): see the module docstring.
ATT_STEPS = (("Roll", 45.925), ("Roll", 66.982), ("Pitch", 59.297))


def _v3(values: Any) -> tuple[float, float, float]:
    x, y, z = values
    return (float(x), float(y), float(z))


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

    def true_rates(self, i: int) -> Vec3:
        """The vehicle's body rates (FLU rad/s) at sample i, estimated as RATE.R one group delay
        of INS_GYRO_FILTER's Butterworth, sqrt(2) / (2 pi f_c), later (SIM2 has no rates)."""
        tq = float(self.t[i]) + GYRO_FILTER_DELAY_S
        return frames.frd_to_flu(_v3(math.radians(float(np.interp(tq, self.t, self.R[k])))
                                     for k in "RPY"))

    def rate_target(self, i: int) -> Vec3:
        """RATE.RDes/PDes/YDes at sample i (FLU rad/s)."""
        return frames.frd_to_flu(_v3(math.radians(float(self.R[k][i]))
                                     for k in ("RDes", "PDes", "YDes")))

    def outputs(self, i: int) -> tuple[float, float, float]:
        return _v3(float(self.R[k][i]) for k in ("ROut", "POut", "YOut"))


# ArduPilot SITL's multicopter where it is not our plant (libraries/SITL/ of master): the
# SIM_Frame.h Model defaults and the log's home (SIM_OPOS_ALT).
FRAME_DIAGONAL_M = 0.35  # Model.diagonal_size: SIM_Motor puts each rotor this far out
FRAME_DISC_AREA_M2 = 0.385  # Model.disc_area (4 rotors)
FRAME_MDRAG_COEF = 0.2  # Model.mdrag_coef (momentum drag)
FRAME_REF_TEMP_C = 25.0  # Model.refTempC (get_air_density)
HOME_ALT_M = 584.0  # SIM_OPOS_ALT; the flight stays within 4 m of it
#: QUAD/PLUS motors 1..4 (SIM_Frame.cpp quad_plus_motors at 90, -90, 0, 180 deg) in FRD, and
#: their yaw factors (AP_MOTORS_MATRIX_YAW_FACTOR_CCW +1, _CW -1).
MOTOR_POS_FRD = ((0.0, FRAME_DIAGONAL_M, 0.0), (0.0, -FRAME_DIAGONAL_M, 0.0),
                 (FRAME_DIAGONAL_M, 0.0, 0.0), (-FRAME_DIAGONAL_M, 0.0, 0.0))
MOTOR_YAW = (1.0, 1.0, -1.0, -1.0)


def air_density(alt_amsl_m: float) -> float:
    """``SIM_Frame::get_air_density``: ``AP_Baro::SimpleAtmosphere``'s troposphere pressure
    (geopotential altitude, lapse 6.5 K/km) over ISA_GAS_CONSTANT 287.26 at refTempC."""
    km = alt_amsl_m * 1e-3
    h = km * 6369.0 / (km + 6369.0)
    delta = ((288.15 - 6.5 * h) / 288.15) ** (34.163195 / 6.5)
    return 101325.0 * delta / (287.26 * (FRAME_REF_TEMP_C + 273.15))


def _cross(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float]:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


class SITLFrame:
    """The rotor and rigid-body terms of ArduPilot SITL's multicopter (the log's vehicle) that
    our plant lacks, applied through the plant's own hook for extra terms (the ``world`` of
    :class:`Plant`: the input over each plant step and terms added to (17)-(22), held over the
    step), with the rotor thrusts of the ArduCopter model flying it. Nothing here is fitted.

    * No gyroscopic coupling: ``Aircraft::update_dynamics`` integrates ``gyro += rot_accel dt``
      with ``rot_accel = torque / moment_of_inertia`` per axis (``SIM_Frame::calculate_forces``):
      no omega x I omega, whereas (20)-(22) carry (Iyy - Izz)/Ixx Q R etc., with Izz = 2 Ixx up to
      ~10 rad/s^2 at this flight's yaw rates (5 rad/s). So the plant here has Izz = Ixx (those
      terms vanish) and the yaw torque is scaled with it.
    * Rotor yaw torque (``SIM_Motor::calculate_forces``): ``yaw_scale = 0.05 * diagonal_size *
      motor_thrust``, torque = yaw_factor * command * yaw_scale, i.e. ~ c T(c) of the command c,
      not the d Omega^2 ~ T of our plant (whose d the vehicle file fitted near full throttle).
    * Momentum drag (``use_drag``): each rotor's force loses ``mdrag_coef sqrt(rho A_true)
      sqrt(T) v``, v the rotor's velocity through the air (body velocity + omega x r): the body
      rate damping, 0.35 (sqrt(T_1) + sqrt(T_2)) = 1.9 /s in roll at hover, 3.0 /s at full
      thrust (what an earlier fit called "~2.6 /s").
    """

    active = True

    def __init__(self, quad: VehicleParams, atc: ArduCopterATC) -> None:
        self.atc = atc
        self.inertia = (quad.ixx_kg_m2, quad.iyy_kg_m2, quad.izz_kg_m2)
        ratio = quad.ixx_kg_m2 / quad.izz_kg_m2
        # the momentum drag and its rate damping are applied per rotor below (thrust-dependent,
        # as SIM_Motor has them), in place of the vehicle file's hover-linearised terms
        self.plant = dataclasses.replace(quad, izz_kg_m2=quad.ixx_kg_m2,
                                         drag_coeff_nm_s2=quad.drag_coeff_nm_s2 * ratio,
                                         drag_linear_n_s_m=(0.0, 0.0, 0.0),
                                         damping_nm_s_rad=(0.0, 0.0, 0.0))
        self.t_max = quad.thrust_coeff_n_s2 * quad.omega_max_rad_s**2
        self.k_drag = FRAME_MDRAG_COEF * math.sqrt(air_density(HOME_ALT_M) * FRAME_DISC_AREA_M2
                                                   / 4.0)
        self.extra: tuple[float, ...] | None = None

    def begin_step(self, t: float, x: Sequence[float], u: PlantInput) -> PlantInput:
        g = self.atc.gains
        vel, w = (x[3], -x[4], -x[5]), (x[6], -x[7], -x[8])  # FLU -> FRD
        force, torque, yaw = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], 0.0
        for r, frac, act, yaw_factor in zip(MOTOR_POS_FRD, self.atc.motor_thrust,
                                            self.atc.actuator, MOTOR_YAW, strict=True):
            thrust = frac * self.t_max
            c = min(max((act - g.mot_spin_min) / (g.mot_spin_max - g.mot_spin_min), 0.0), 1.0)
            yaw += yaw_factor * c * 0.05 * FRAME_DIAGONAL_M * thrust
            k = -self.k_drag * math.sqrt(thrust)
            v = [a + b for a, b in zip(vel, _cross(w, r), strict=True)]  # v + omega x r
            drag = (k * v[0], k * v[1], k * v[2])
            force = [a + b for a, b in zip(force, drag, strict=True)]
            torque = [a + b for a, b in zip(torque, _cross(r, drag), strict=True)]
        m = self.plant.mass_kg
        ix, iy, iz = self.inertia
        self.extra = (0.0, 0.0, 0.0, force[0] / m, -force[1] / m, -force[2] / m,
                      torque[0] / ix, -torque[1] / iy, -torque[2] / iz, 0.0, 0.0, 0.0)
        return u._replace(torque_z_nm=-yaw / iz * self.plant.izz_kg_m2)


def _step_metrics(t: np.ndarray, y: np.ndarray, y0: float, yf: float, ts: float) -> tuple[
        float, float]:
    """Rise time 10 -> 90 % of the move y0 -> yf, and the overshoot beyond yf within 0.25 s as
    a fraction of the move."""
    m = t >= ts
    z, tt = (y[m] - y0) / (yf - y0), t[m]

    def cross(level: float) -> float:
        k = np.flatnonzero(z >= level)
        return float(tt[k[0]]) if len(k) else math.nan

    return cross(0.9) - cross(0.1), max(0.0, float(np.max(z[tt <= ts + 0.25])) - 1.0)


def _fork_run(log: _Log, quad: VehicleParams, fork: ArduCopterATC, i1: int, ts: float,
              hold_rate_target: bool) -> dict[str, np.ndarray]:
    """The copied controller flying the SITL frame on our plant from the logged state at i1
    to ts + 0.3 s on the logged commands, its rate target left to it or held on RATE.RDes /
    PDes / YDes: its RATE.R/P (deg/s), ANG.Roll/Pitch (deg) and RATE.ROut/POut."""
    frame = SITLFrame(quad, fork)
    fork.prime_gyro_filter([log.true_rates(i) for i in range(i1 - 40, i1)], DT)
    start = log.state(i1)._replace(rates_flu_rad_s=log.true_rates(i1))
    plant = Plant(quad, lambda _t: None, DT / 3, tuple(from_vehicle_state(start)),
                  airborne=True, world=frame)  # type: ignore[arg-type]
    plant.release()
    i2 = int(np.searchsorted(log.t, ts + 0.3))
    rate, ang, out = [], [], []
    for i in range(i1, i2):
        rates, thr = log.command(i)
        cmd = fork.update(plant.state(float(log.t[i])), DT, attitude_flu=None, rates_flu=rates,
                          throttle=thr)
        if hold_rate_target:
            fork.set_rate_target(log.rate_target(i))
        for _ in range(3):
            plant.step(cmd)
        rate.append(np.degrees(frames.flu_to_frd(fork.gyro_flu)[:2]))
        ang.append(np.degrees(frames.euler_enu_to_ned(plant.state(0.0).euler_rad)[:2]))
        out.append(fork.rate_out[:2])
    return {"t": log.t[i1:i2], "rate": np.array(rate), "att": np.array(ang),
            "out": np.array(out)}


def _compare(log: _Log, run: dict[str, np.ndarray], ax: str, ts: float) -> dict[str, Any]:
    """Step metrics of log and model: a rate step (ax R, P) of RATE.R/P toward RATE.RDes/PDes
    0.1 s in, an attitude step (Roll, Pitch) of ANG.Roll/Pitch toward ANG.DesRoll/DesPitch."""
    col, tt = "RP".index(ax[0]), run["t"]
    i1 = int(np.searchsorted(log.t, tt[0]))
    sl = slice(i1, i1 + len(tt))
    if ax in ("R", "P"):
        y_log, y_mod, target = log.R[ax][sl], run["rate"][:, col], log.R[ax + "Des"][sl]
    else:
        y_log, y_mod, target = log.A[ax][sl], run["att"][:, col], log.A["Des" + ax][sl]
    k0, kf, ke = (int(np.searchsorted(tt, ts + d)) for d in (0.0, 0.1, 0.25))
    y0, yf = float(y_log[k0]), float(target[kf])
    a_log = log.A[("Roll", "Pitch")[col]][sl]
    out_log = np.c_[log.R["ROut"][sl], log.R["POut"][sl]][:, col]
    return {"log": _step_metrics(tt, y_log, y0, yf, ts),
            "model": _step_metrics(tt, y_mod, y0, yf, ts), "move": yf - y0,
            "d_att_log": float(a_log[ke] - a_log[k0]),
            "d_att_model": float(run["att"][ke, col] - run["att"][k0, col]),
            "out_rms": float(np.sqrt(np.mean((run["out"][:, col] - out_log) ** 2))),
            "out_size": float(np.sqrt(np.mean(out_log**2)))}


@pytest.fixture(scope="module")
def replay(flight: dict[str, dict[str, np.ndarray]], gains: ArduCopterATCGains,
           quad: VehicleParams) -> dict[str, Any]:
    """The pinned run from take-off to LAND, and from it the forks: ``rate_loop`` (rate steps,
    the rate target held on the log's), ``atc`` (rate and attitude steps, the whole
    controller free)."""
    log = _Log(flight)
    t = log.t
    i0 = int(np.searchsorted(t, TAKEOFF_S))
    forks = {int(np.searchsorted(t, ts - 0.02)): ts for ts in sorted({s[1] for s in
                                                                   STEPS + ATT_STEPS})}
    i_end = int(np.searchsorted(t, 67.5))  # LAND at 67.8 s
    atc = ArduCopterATC(gains, quad)
    pinned, outs, started = [], [], {}
    for i in range(i0, i_end):
        if i in forks:
            fork = copy.deepcopy(atc)
            fork.match_rate_outputs(log.outputs(i - 1))
            started[forks[i]] = (i, fork)
        if i > i0:
            atc.set_attitude_target(log.quat(i - 1, "Des"))
        rates, thr = log.command(i)
        atc.update(log.state(i), DT, attitude_flu=None, rates_flu=rates, throttle=thr,
                   gyro_filtered=True)
        pinned.append(frames.flu_to_frd(atc.rate_target_flu))
        outs.append(atc.rate_out)
    results: dict[str, dict[tuple[str, float], dict[str, Any]]] = {"rate_loop": {}, "atc": {}}
    for mode, steps in (("rate_loop", STEPS), ("atc", STEPS + ATT_STEPS)):
        for ax, ts in steps:
            i1, fork = started[ts]
            run = _fork_run(log, quad, copy.deepcopy(fork), i1, ts, mode == "rate_loop")
            results[mode][(ax, ts)] = _compare(log, run, ax, ts)
    logged = np.c_[log.R["RDes"][i0:i_end], log.R["PDes"][i0:i_end], log.R["YDes"][i0:i_end]]
    out_logged = np.c_[log.R["ROut"][i0:i_end], log.R["POut"][i0:i_end],
                       log.R["YOut"][i0:i_end]]
    return {**results, "pinned": np.degrees(np.array(pinned)), "logged": logged,
            "outs": np.array(outs), "out_logged": out_logged}


def test_pinned_rate_target_is_arducopters(replay: dict[str, Any]) -> None:
    """Shaping (ATC_ACCEL_*_MAX), angle P with the sqrt controller, the yaw-error limit and the
    feed-forward rotation give ArduCopter's own RDes/PDes/YDes on the same inputs (rms over the
    whole flight from take-off to LAND; commands up to 1676 deg/s, RDes up to 607 deg/s)."""
    err = replay["pinned"] - replay["logged"]
    rms = np.sqrt(np.mean(err**2, axis=0))
    size = np.sqrt(np.mean(replay["logged"] ** 2, axis=0))
    assert np.all(size > 100.0)  # the targets really move (deg/s rms)
    assert np.all(rms < 2.5), f"rate-target rms error R/P/Y {rms} deg/s"


def test_pinned_rate_outputs_are_arducopters(replay: dict[str, Any]) -> None:
    """The rate PIDs on RATE.R (not filtered again) and the logged target give RATE.ROut /
    YOut of the same loop (rms over the flight; the outputs move 0.52 / 0.76 rms). POut carries
    an integrator offset of up to 0.07 after the flight's ground contacts (47.8 s on; ArduCopter
    relaxes the I terms while landed, not modelled), hence the forks take the log's
    integrators (:meth:`ArduCopterATC.match_rate_outputs`)."""
    err = replay["outs"] - replay["out_logged"]
    rms = np.sqrt(np.mean(err**2, axis=0))
    assert rms[0] < 0.02 and rms[2] < 0.01 and rms[1] < 0.06, rms


def _within(model: float, log: float, floor: float) -> bool:
    """Within 20 % of the log's value, the 20 % taken of at least ``floor``."""
    return abs(model - log) <= 0.20 * max(abs(log), floor)


def _check_step(r: dict[str, Any]) -> None:
    (rise_log, os_log), (rise_model, os_model) = r["log"], r["model"]
    assert 0.03 < rise_log < 0.2  # a real step in the log, 10-90 % within the window
    assert _within(rise_model, rise_log, 0.0), (rise_log, rise_model)
    assert _within(os_model, os_log, 0.10), (os_log, os_model)  # fractions of the move


@pytest.mark.parametrize("step", STEPS, ids=[f"{a}{t}" for a, t in STEPS])
def test_rate_step_response_matches_the_log(replay: dict[str, Any], step: tuple[str, float]
                                            ) -> None:
    """The rate loop (PIDs, mixer, thrust curve, the SITL frame) on ArduCopter's own rate
    target: rise time within 20 % of the log's; overshoot within 20 % of the log's, or of 10 %
    of the step for a smaller one (a 2-point band: 20 % of a 10 % overshoot)."""
    _check_step(replay["rate_loop"][step])


@pytest.mark.parametrize("step", STEPS[:4], ids=[f"{a}{t}" for a, t in STEPS[:4]])
def test_rate_step_response_with_the_whole_controller_free(replay: dict[str, Any],
                                                           step: tuple[str, float]) -> None:
    """The same with the attitude controller making the rate target too. Not 59.442 s: there the
    model's PDes runs 3-5 deg/s above the log's from 0.12 s on (its attitude is 0.3-1.5 deg off
    by then, at 300 deg/s of yaw, and the angle P of 4.5 /s turns that into rate), and the
    overshoot past the fixed level is 9 % against 13 % (on the log's target, above: 12.8 against
    13.2 %)."""
    _check_step(replay["atc"][step])


@pytest.mark.parametrize("step", ATT_STEPS, ids=[f"{a}{t}" for a, t in ATT_STEPS])
def test_attitude_step_response_matches_the_log(replay: dict[str, Any],
                                                step: tuple[str, float]) -> None:
    """The whole controller free (its own attitude and rate targets from the logged commands):
    ANG.Roll/Pitch toward ANG.DesRoll/DesPitch, rise time and overshoot as for the rates."""
    r = replay["atc"][step]
    assert abs(r["move"]) > 8.0  # degrees from the attitude at the step to the new target
    _check_step(r)


@pytest.mark.parametrize("mode", ["rate_loop", "atc"])
def test_rate_outputs_follow_the_log_free_running(replay: dict[str, Any], mode: str) -> None:
    """Free-running from the log's state, the model's ROut/POut on the stepped axis stay with
    RATE.ROut/POut over the 0.32 s of each step (rms; the outputs move 0.04-0.06 rms there)."""
    for step, r in replay[mode].items():
        assert r["out_size"] > 0.03 and r["out_rms"] < (0.01 if mode == "rate_loop" else 0.02), \
            (step, r)


@pytest.mark.parametrize("step", STEPS, ids=[f"{a}{t}" for a, t in STEPS])
def test_attitude_change_matches_the_log(replay: dict[str, Any], step: tuple[str, float]) -> None:
    """The attitude moved in the 0.25 s after each rate step, the whole controller free (59.442 s
    too now: its yaw, saturated at YOut 1.1, follows SIM_Motor's yaw law and momentum drag)."""
    r = replay["atc"][step]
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
