"""Setpoint against estimate for each control loop, and the commands and motor outputs, from a
read log (any format) in the paper's frames, for :mod:`smc_offboard.logs.quality`.

* position, velocity: LOCAL_POSITION_NED / vehicle_local_position / XKF1 against
  POSITION_TARGET_LOCAL_NED (or the SET_ sent to the vehicle) / vehicle_local_position_setpoint,
  trajectory_setpoint / PSCN, PSCE, PSCD;
* attitude: ATTITUDE / vehicle_attitude / ANG, ATT against ATTITUDE_TARGET /
  vehicle_attitude_setpoint / ANG, ATT Des*;
* rate: ATTITUDE rates / vehicle_angular_velocity / RATE R, P, Y against ATTITUDE_TARGET body
  rates (or the SET_ sent) / vehicle_rates_setpoint / RATE RDes, PDes, YDes;
* altitude (DataFlash): CTUN Alt against DAlt.

smc-offboard's SMC arrays, when the log has them, give the position and attitude loops and
the thrust/torque commands (the controller's own samples, in N and N m). Each setpoint is held
on the estimate's samples for at most :func:`smc_offboard.logs.tracks.max_age`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from smc_offboard.logs import tracks
from smc_offboard.logs.reader import MOTOR_COLUMNS, PWM_MAX_US, PWM_MIN_US, RawLog, Series
from smc_offboard.logs.segments import Vehicle
from smc_offboard.wire.log_schema import PHASES

#: Loop -> (axes, unit, whether the axes are angles).
LOOPS: dict[str, tuple[tuple[str, ...], str, bool]] = {
    "position": (("x", "y", "z"), "m", False),
    "velocity": (("vx", "vy", "vz"), "m/s", False),
    "attitude": (("phi", "theta", "psi"), "rad", True),
    "rate": (("p", "q", "r"), "rad/s", False),
    "altitude": (("alt",), "m", False),
}
#: A PWM output counts as a motor between PWM_MIN_US and PWM_MAX_US; 0 means unused.
#: A channel that never goes this far above PWM_MIN is not a motor; below PWM_MIN by more than
#: PWM_DISARMED_US (PX4's 900 us disarmed, 0 unused) a motor is off, not at its lower limit.
PWM_DRIVEN_US, PWM_DISARMED_US = 100.0, 50.0


@dataclass(frozen=True)
class Track:
    """Estimate and held setpoint on the estimate's samples (``t``: log time, ``clock``: the
    sender's own clock, for spectra)."""

    t: np.ndarray
    est: np.ndarray
    sp: np.ndarray
    angle: bool = False
    #: The times of the setpoint's own samples (steps need it sampled before and after).
    sp_t: np.ndarray | None = None


@dataclass(frozen=True)
class Signals:
    """Uniformly named command channels of one source, for spectra."""

    source: str
    t: np.ndarray  # log time
    clock: np.ndarray  # the sender's clock (s): the sample rate comes from it
    channels: dict[str, np.ndarray]
    unit: str


@dataclass
class Loops:
    tracks: dict[str, dict[str, Track]] = field(default_factory=dict)
    sources: dict[str, str] = field(default_factory=dict)
    commands: Signals | None = None
    motors: Signals | None = None


def _veh(raw: RawLog, kind: str, v: Vehicle) -> Series:
    return raw.series[kind].from_source(v.sysid, v.compid)


def _name(raw: RawLog, kind: str, default: str) -> str:
    return raw.names.get(kind, default)


def _held(est: Series, sp: Series, pairs: tuple[tuple[str, str], ...], angle: bool) -> dict[
        str, Track]:
    out: dict[str, Track] = {}
    if len(est) < 2 or len(sp) < 1:
        return out
    age = tracks.max_age(sp.t)
    for e_col, s_col in pairs:
        y = tracks.hold(est.t, sp.t, sp.cols[s_col], age)
        if np.any(np.isfinite(y) & np.isfinite(est.cols[e_col])):
            out[e_col] = Track(est.t, est.cols[e_col], y, angle, sp.t)
    return out


def _sent_to(raw: RawLog, kind: str, v: Vehicle) -> Series:
    s = raw.series[kind]
    return s.select((s.cols["target"] // 256) == v.sysid) if len(s) else s


def _smc_rows(raw: RawLog) -> Series | None:
    s = raw.series["smc"]
    s = s.select(s.cols["phase"] == PHASES["scenario"]) if len(s) else s
    return s if len(s) >= 2 else None


def build(raw: RawLog, v: Vehicle | None) -> Loops:
    out = Loops()
    smc = _smc_rows(raw)
    if smc is not None:
        for loop, pairs in (("position", (("x", "x_ref"), ("y", "y_ref"), ("z", "z_ref"))),
                            ("attitude", (("phi", "phi_ref"), ("theta", "theta_ref"),
                                          ("psi", "psi_ref")))):
            out.tracks[loop] = {a: Track(smc.t, smc.cols[a], smc.cols[r], loop == "attitude",
                                         smc.t) for a, r in pairs}
            out.sources[loop] = "SMC arrays (the controller's state and references)"
        out.commands = Signals("SMC arrays", smc.t, smc.boot_s, {
            "thrust": smc.cols["thrust_n"], "tau_x": smc.cols["tau_x_nm"],
            "tau_y": smc.cols["tau_y_nm"], "tau_z": smc.cols["tau_z_nm"]}, "N, N m")
    if v is None:
        return out
    pos = _veh(raw, "local_position", v)
    sp = tracks.setpoint_series(raw, v)
    if sp is not None:
        name, s = sp
        pos_name = _name(raw, "local_position", "LOCAL_POSITION_NED")
        if "position" not in out.tracks:
            t = _held(pos, s, (("x", "x_ref"), ("y", "y_ref"), ("z", "z_ref")), False)
            if t:
                out.tracks["position"] = t
                out.sources["position"] = f"{pos_name} against {name}"
        t = _held(pos, s, (("vx", "vx_ref"), ("vy", "vy_ref"), ("vz", "vz_ref")), False)
        if t:
            out.tracks["velocity"] = t
            out.sources["velocity"] = f"{pos_name} against {name}"
    att = _veh(raw, "attitude", v)
    if not len(att):
        att = _veh(raw, "attitude_quaternion", v)
    att_name = _name(raw, "attitude", "ATTITUDE")
    if "attitude" not in out.tracks:
        t = _held(att, _veh(raw, "attitude_target", v),
                  (("phi", "phi"), ("theta", "theta"), ("psi", "psi")), True)
        if t:
            out.tracks["attitude"] = t
            out.sources["attitude"] = (f"{att_name} against "
                                       f"{_name(raw, 'attitude_target', 'ATTITUDE_TARGET')}")
    rates = _veh(raw, "body_rates", v)
    rates_name = _name(raw, "body_rates", f"{att_name} body rates")
    if not len(rates):
        rates = att
    for kind, default in (("rate_target", "rate_target"),
                          ("attitude_target", "ATTITUDE_TARGET body rates")):
        t = _held(rates, _veh(raw, kind, v), (("p", "p"), ("q", "q"), ("r", "r")), False)
        if t:
            out.tracks["rate"] = t
            out.sources["rate"] = f"{rates_name} against {_name(raw, kind, default)}"
            break
    else:
        sent = _sent_to(raw, "set_attitude_target", v)
        t = _held(rates, sent, (("p", "p"), ("q", "q"), ("r", "r")), False)
        if t:
            out.tracks["rate"] = t
            out.sources["rate"] = f"{rates_name} against SET_ATTITUDE_TARGET body rates (sent)"
    alt = _veh(raw, "altitude", v)
    if len(alt) >= 2:
        out.tracks["altitude"] = {"alt": Track(alt.t, alt.cols["alt"], alt.cols["alt_ref"],
                                               False, alt.t)}
        out.sources["altitude"] = "CTUN Alt against DAlt"
    if out.commands is None:
        out.commands = _commands(raw, v)
    out.motors = _motors(raw, v)
    return out


def _commands(raw: RawLog, v: Vehicle) -> Signals | None:
    ac = _veh(raw, "actuator_control", v)
    if len(ac) >= 8:
        return Signals(_name(raw, "actuator_control", "ACTUATOR_CONTROL_TARGET"), ac.t,
                       ac.boot_s, {"thrust": ac.cols["throttle"], "tau_x": ac.cols["roll"],
                                   "tau_y": ac.cols["pitch"], "tau_z": ac.cols["yaw"]},
                       "normalised")
    for kind, name in (("rate_target", "vehicle_rates_setpoint thrust"),
                       ("attitude_target", "ATTITUDE_TARGET thrust")):
        s = _veh(raw, kind, v)
        if len(s) >= 8 and np.any(np.isfinite(s.cols["thrust"])):
            return Signals(_name(raw, kind, name), s.t, s.boot_s, {"thrust": s.cols["thrust"]},
                           "normalised")
    sent = _sent_to(raw, "set_attitude_target", v)
    if len(sent) >= 8 and np.any(np.isfinite(sent.cols["thrust"])):
        return Signals("SET_ATTITUDE_TARGET thrust (sent)", sent.t, sent.boot_s,
                       {"thrust": sent.cols["thrust"]}, "normalised")
    return None


def _motors(raw: RawLog, v: Vehicle) -> Signals | None:
    m = _veh(raw, "motors", v)
    if len(m) >= 8:
        used = {c: m.cols[c] for c in MOTOR_COLUMNS if np.any(np.isfinite(m.cols[c]))}
        if used:
            return Signals(_name(raw, "motors", "motors"), m.t, m.boot_s, used, "0..1")
    s = _veh(raw, "servo_output", v)
    if len(s) < 8:
        return None
    used = {}
    for i, us in enumerate(s.cols.values(), start=1):
        if np.nanmax(us, initial=0.0) >= PWM_MIN_US + PWM_DRIVEN_US:  # driven: a motor
            norm = (us - PWM_MIN_US) / (PWM_MAX_US - PWM_MIN_US)
            used[f"m{i}"] = np.where(us < PWM_MIN_US - PWM_DISARMED_US, np.nan, norm)
    if not used:
        return None
    return Signals(f"SERVO_OUTPUT_RAW over {PWM_MIN_US:g}..{PWM_MAX_US:g} us", s.t, s.boot_s,
                   used, "0..1")
