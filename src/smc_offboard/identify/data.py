"""The samples an identification needs, from a read log of any format, on one uniform grid
over the spans where the vehicle flies.

* body rates: ``body_rates`` (ULog vehicle_angular_velocity, DataFlash RATE) or ATTITUDE's;
* attitude: ATTITUDE / vehicle_attitude / ANG, ATT;
* velocity: LOCAL_POSITION_NED / vehicle_local_position / XKF1 (ENU);
* normalised torques (FLU) and collective thrust 0..1: ACTUATOR_CONTROL_TARGET (the vehicle's),
  else the SET_ACTUATOR_CONTROL_TARGET sent to it (a tlog of ``smc-offboard --output
  actuator``), vehicle_torque_setpoint / vehicle_thrust_setpoint (ULog), RATE ROut, POut, YOut
  and CTUN ThO (DataFlash), else an ArduCopter's motors (SERVO_OUTPUT_RAW, RCOU) back through
  its thrust curve and mixer (:mod:`~smc_offboard.identify.motors`: the applied torques and
  collective); a missing collective falls back on the thrust of the rate or attitude
  setpoints.

A DataFlash log's applied collective (MOTB ThrOut through the mixer's compensation gain,
:data:`~smc_offboard.logs.dataflash.MIXER_THRUST`) comes first: the commanded one (RATE AOut,
CTUN ThO) is the mixer's input, which it lowers to keep attitude authority; logged at 10 Hz, it
is kept only at its own samples (``thrust_step``), and with it the thrust is fitted even where
the rates are too slow for the rotation. Its commands go through INS_GYRO_FILTER (the rates'
known lag, :func:`_gyro_lag`) and its yaw is fitted only where the mixer applied it
(:func:`_yaw_applied`).

Every series is put on the sender's clock (``boot_s``) when all of them have one, else on the
log's time. Flying: armed, at least :data:`AIRBORNE_M` above the lowest height of the armed
time, :data:`TRIM_S` cut at each end of a run, runs of at least :data:`MIN_RUN_S` kept.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from smc_offboard.autopilots.ardupilot_atc import LowPass2p, mix_plus
from smc_offboard.identify.convention import torque_factors
from smc_offboard.identify.motors import motor_commands
from smc_offboard.logs import segments, tracks
from smc_offboard.logs.dataflash import MIXER_THRUST
from smc_offboard.logs.reader import RawLog, Series

AIRBORNE_M = 0.4
TRIM_S = 1.0
MIN_RUN_S = 2.0
#: The grid step: the rate series' median step, split to at most :data:`DT_FINE` (the delay's
#: resolution); a rate series logged slower than :data:`DT_MAX` cannot be differentiated.
DT_FINE, DT_MAX = 0.004, 0.02
#: A thrust-only fit (rates too slow) takes a velocity logged this often (s) or faster.
DT_MAX_VELOCITY = 0.1


class NoFlight(Exception):
    """The log has nothing to identify from (one line: what is missing)."""


@dataclass
class FlightData:
    """Uniform samples over the flying runs (``runs``: index ranges into the arrays)."""

    t: np.ndarray  # log time (s)
    dt: float
    rates: np.ndarray  # (n, 3) FLU rad/s
    euler: np.ndarray  # (n, 3) phi, theta, psi (rad, psi unwrapped)
    vel: np.ndarray  # (n, 3) ENU m/s (NaN if the log has none)
    torque: np.ndarray  # (n, 3) normalised FLU (NaN if none)
    thrust: np.ndarray  # (n,) collective 0..1 (NaN if none)
    runs: list[tuple[int, int]]
    sources: dict[str, str] = field(default_factory=dict)
    #: no motor at its limits (where the log has motor outputs; else all True)
    free: np.ndarray = field(default_factory=lambda: np.ones(0, bool))
    #: (n, 3) the autopilot's body-rate setpoint (FLU rad/s; NaN where the log has none fast
    #: enough): the instruments of the rotation fits
    rate_sp: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    #: the thrust's own sample step (s) when it is slower than the grid (then NaN between its
    #: samples, each at its nearest grid point); 0 when it is held on the grid
    thrust_step: float = 0.0
    #: why the rotation cannot be fitted though the thrust can (rates too slow), else ""
    rates_why: str = ""
    #: the velocity's own sample step (s)
    vel_step: float = 0.0
    #: where the mixer applied the commanded yaw (ArduCopter: :func:`_yaw_applied`; empty:
    #: everywhere)
    yaw_free: np.ndarray = field(default_factory=lambda: np.ones(0, bool))

    def free_axis(self, i: int) -> np.ndarray:
        """The samples of axis ``i`` with no motor at a limit and (yaw) no yaw cut."""
        return self.free & self.yaw_free if i == 2 and len(self.yaw_free) else self.free

    def rate_noise(self) -> float:
        """The largest axis's std of the body rates less their 20 ms moving average over the
        runs (rad/s): the gyro's white noise, where the vehicle's own motion is slower."""
        w = max(3, int(round(0.02 / self.dt)) | 1)
        parts = []
        for a, b in self.runs:
            r = self.rates[a:b]
            sm = np.column_stack([np.convolve(r[:, j], np.ones(w) / w, mode="same")
                                  for j in range(3)])
            parts.append((r - sm)[w:-w])
        return float(np.max(np.std(np.concatenate(parts), axis=0)))

    def span(self, i0: int, i1: int) -> str:
        return f"t {self.t[i0]:.1f}-{self.t[i1 - 1]:.1f} s"

    def segment_text(self) -> str:
        return ", ".join(self.span(a, b) for a, b in self.runs)


def _vehicle_series(raw: RawLog, kind: str) -> Series | None:
    s = raw.series.get(kind)
    if s is None or len(s) < 8:
        return None
    v = segments.find_vehicle(raw.heartbeats)
    if v is not None and raw.format == "tlog":
        own = s.from_source(v.sysid, v.compid)
        if len(own) >= 8:
            return own
    return s


def _sent_series(raw: RawLog, kind: str) -> Series | None:
    s = raw.series.get(kind)
    if s is None or len(s) < 8:
        return None
    v = segments.find_vehicle(raw.heartbeats)
    if v is not None and "target" in s.cols:
        mine = s.select(s.cols["target"] == v.sysid * 256 + v.compid)
        if len(mine) >= 8:
            return mine
    return s


def _commands(raw: RawLog) -> tuple[Series | None, str]:
    ac = _vehicle_series(raw, "actuator_control")
    if ac is not None and np.any(np.isfinite(ac.cols["roll"])):
        return ac, raw.names.get("actuator_control", "ACTUATOR_CONTROL_TARGET")
    sent = _sent_series(raw, "set_actuator_control")
    if sent is not None:
        return sent, "SET_ACTUATOR_CONTROL_TARGET (sent)"
    return motor_commands(raw)


def _thrust_series(raw: RawLog, cmd: Series | None, cmd_name: str) -> tuple[
        Series | None, str, str]:
    """(series, column, name) of the collective thrust 0..1."""
    mixer = raw.series.get(MIXER_THRUST)
    if mixer is not None and np.count_nonzero(np.isfinite(mixer.cols["thrust"])) >= 8:
        return mixer, "thrust", raw.names.get(MIXER_THRUST, MIXER_THRUST)
    if cmd is not None and np.count_nonzero(np.isfinite(cmd.cols.get(
            "throttle", np.zeros(0)))) >= 8:
        return cmd, "throttle", f"collective of {cmd_name}"
    alt = _vehicle_series(raw, "altitude")
    if alt is not None and np.count_nonzero(np.isfinite(alt.cols["thrust"])) >= 8:
        return alt, "thrust", "CTUN ThO"
    for kind in ("rate_target", "attitude_target"):
        s = _vehicle_series(raw, kind)
        if s is not None and np.count_nonzero(np.isfinite(s.cols["thrust"])) >= 8:
            return s, "thrust", raw.names.get(kind, kind) + " thrust"
    return None, "", "none"


def _clock(series: list[Series]) -> bool:
    """Whether every series has the sender's clock."""
    return all(np.all(np.isfinite(s.boot_s)) for s in series)


def _sorted_finite(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    ok = np.isfinite(y) & np.isfinite(t)
    order = np.argsort(t[ok], kind="stable")
    return t[ok][order], y[ok][order]


def _interp(tg: np.ndarray, t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``y`` at ``tg`` (:func:`~smc_offboard.logs.tracks.interpolate`: NaN outside and in gaps)."""
    return tracks.interpolate(tg, *_sorted_finite(t, y))


def _hold(tg: np.ndarray, t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Zero-order hold of ``y`` (a command holds until the next, for at most 0.1 s)."""
    t, y = _sorted_finite(t, y)
    return tracks.hold(tg, t, y, age_s=0.1) if len(t) >= 2 else np.full(len(tg), np.nan)


def _at_samples(tg: np.ndarray, t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``y`` at the grid point nearest each of its samples inside the grid, NaN elsewhere."""
    t, y = _sorted_finite(t, y)
    out = np.full(len(tg), np.nan)
    inside = (t >= tg[0]) & (t <= tg[-1]) if len(tg) else np.zeros(len(t), bool)
    idx = np.clip(np.searchsorted(tg, t[inside]), 0, len(tg) - 1)
    prev = np.clip(idx - 1, 0, len(tg) - 1)
    idx = np.where(np.abs(tg[prev] - t[inside]) < np.abs(tg[idx] - t[inside]), prev, idx)
    out[idx] = y[inside]
    return out


def _thrust_on_grid(tg: np.ndarray, t: np.ndarray, y: np.ndarray,
                    applied: bool) -> tuple[np.ndarray, float]:
    """(thrust on the grid, its sample step if it is the mixer's ``applied`` collective logged
    slower than :data:`DT_MAX`, else 0: a command holds, an applied value is an instant's)."""
    step = _step(t[np.isfinite(t)])
    if applied and DT_MAX < step < math.inf:
        return _at_samples(tg, t, y), step
    return _hold(tg, t, y), 0.0


def _runs(mask: np.ndarray, dt: float) -> list[tuple[int, int]]:
    trim, need = int(round(TRIM_S / dt)), int(round(MIN_RUN_S / dt))
    edges = np.flatnonzero(np.diff(np.concatenate(([0], mask.astype(np.int8), [0]))))
    out = []
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        a, b = int(a) + trim, int(b) - trim
        if b - a >= need:
            out.append((a, b))
    return out


def _within(t: np.ndarray, spans: list[segments.Span]) -> np.ndarray:
    out = np.zeros(len(t), bool)
    for sp in spans:
        out |= (t >= sp.t0_s) & (t <= sp.t1_s)
    return out


def _armed(raw: RawLog, t_log: np.ndarray, offboard: bool) -> tuple[np.ndarray, str]:
    """(armed, how it is known); with commands the log saw sent (not applied), also in
    OFFBOARD / GUIDED. A log with no vehicle status, or one that never says armed (an older
    arming_state), counts all of it: its height alone then says where the vehicle flies."""
    v = segments.find_vehicle(raw.heartbeats)
    if v is None:
        return np.ones(len(t_log), bool), "no vehicle status in the log: by height alone"
    armed = _within(t_log, segments.armed_intervals(raw, v))
    if not np.any(armed):
        return np.ones(len(t_log), bool), "the log never says armed: by height alone"
    if offboard:
        armed &= _within(t_log, segments.offboard_segments(raw, v))
        return armed, "armed in OFFBOARD / GUIDED (the commands are those sent)"
    return armed, "armed"


def flight_data(raw: RawLog) -> FlightData:
    """The log's samples over its flying runs; :class:`NoFlight` when there is none."""
    name = raw.path.name
    rates_s = _vehicle_series(raw, "body_rates")
    att = _vehicle_series(raw, "attitude")
    if rates_s is None or not np.any(np.isfinite(rates_s.cols["p"])):
        rates_s = att
    if att is None or rates_s is None:
        raise NoFlight(f"{name}: no attitude and body rates in the log")
    pos = _vehicle_series(raw, "local_position")
    if pos is None:
        raise NoFlight(f"{name}: no local position (height) in the log: cannot tell where it "
                       "flies")
    cmd, cmd_name = _commands(raw)
    thr, thr_col, thr_name = _thrust_series(raw, cmd, cmd_name)
    used = [s for s in (rates_s, att, pos, cmd, thr) if s is not None]
    boot = _clock(used)

    def tt(s: Series) -> np.ndarray:
        return s.boot_s if boot else s.t

    applied = thr is not None and thr is raw.series.get(MIXER_THRUST)
    base, rates_why = _time_base(name, rates_s, pos, applied, tt)
    tr = tt(base)
    step = _step(tr)
    dt = step / math.ceil(step / DT_FINE - 1e-9) if step > DT_FINE else max(step, 1e-4)
    tg = np.arange(np.nanmin(tr), np.nanmax(tr), dt)
    order = np.argsort(tr, kind="stable")
    t_log = np.interp(tg, tr[order], base.t[order])  # lockstep: sim time is not wall time
    rates = np.column_stack([_interp(tg, tt(rates_s), rates_s.cols[c]) if not rates_why else
                             np.full(len(tg), np.nan) for c in ("p", "q", "r")])
    ta = tt(att)
    euler = np.column_stack([_interp(tg, ta, att.cols["phi"]), _interp(tg, ta, att.cols[
        "theta"]), _interp(tg, ta, np.unwrap(np.nan_to_num(att.cols["psi"])))])
    tp = tt(pos)
    vel = np.column_stack([_interp(tg, tp, pos.cols[c]) for c in ("vx", "vy", "vz")])
    z = _interp(tg, tp, pos.cols["z"])
    factors, unit = torque_factors(raw, cmd_name)
    torque = (np.full((len(tg), 3), np.nan) if cmd is None else np.column_stack(
        [_hold(tg, tt(cmd), cmd.cols[c]) * k for c, k in zip(("roll", "pitch", "yaw"), factors,
                                                              strict=True)]))
    torque, sources_gyro = _gyro_lag(raw, torque, dt)
    thrust, thrust_step = ((np.full(len(tg), np.nan), 0.0) if thr is None else
                           _thrust_on_grid(tg, tt(thr), thr.cols[thr_col], applied))
    armed, armed_how = _armed(raw, t_log, offboard=cmd is not None and "sent" in cmd_name)
    if not np.any(armed):
        raise NoFlight(f"{name}: no flight (never armed in OFFBOARD / GUIDED, where the "
                       "commands in the log are those the vehicle flew)")
    ground = float(np.nanpercentile(z[armed], 2)) if np.any(np.isfinite(z[armed])) else np.nan
    finite = ((np.all(np.isfinite(rates), axis=1) | bool(rates_why))
              & np.all(np.isfinite(euler), axis=1))
    with np.errstate(invalid="ignore"):
        flying = armed & finite & (z - ground > AIRBORNE_M)
    runs = _runs(flying, dt)
    if not runs:
        raise NoFlight(f"{name}: no flight ({armed_how}; never {AIRBORNE_M:g} m above its "
                       f"lowest height for {MIN_RUN_S + 2 * TRIM_S:g} s)")
    sources = {"rates": raw.names.get("body_rates" if rates_s is not att else "attitude",
                                      "ATTITUDE"),
               "attitude": raw.names.get("attitude", "ATTITUDE"),
               "velocity": raw.names.get("local_position", "LOCAL_POSITION_NED"),
               "torque": cmd_name, "torque unit": unit, "thrust": thr_name,
               "clock": "the sender's clock" if boot else "the log's time",
               "flying": f"{armed_how}, {AIRBORNE_M:g} m above the lowest height"}
    free = _unsaturated(raw, tg, tt)
    sources["saturation"] = ("motor outputs within " f"{MOTOR_EDGE:g}..{1 - MOTOR_EDGE:g} "
                             f"({raw.names.get('motors', 'motors')})" if not np.all(free)
                             else "no motor at a limit in the log (or no motor outputs)")
    rate_sp, sources["instruments"] = _rate_setpoint(raw, tg, tt)
    if sources_gyro:
        sources["gyro filter"] = sources_gyro
    yaw_free, yaw_how = _yaw_applied(raw, cmd, tg, tt)
    if yaw_how:
        sources["yaw"] = yaw_how
    return FlightData(t_log, dt, rates, euler, vel, torque, thrust, runs, sources, free, rate_sp,
                      thrust_step=thrust_step, yaw_free=yaw_free, rates_why=rates_why,
                      vel_step=_step(tp))


def _step(t: np.ndarray) -> float:
    return float(np.median(np.diff(np.sort(t)))) if len(t) > 1 else math.inf


def _time_base(name: str, rates_s: Series, pos: Series, applied_thrust: bool,
               tt: Callable[[Series], np.ndarray]) -> tuple[Series, str]:
    """(the series the grid follows, why the rotation cannot be fitted): the body rates; with
    rates logged under 50 Hz (they cannot be differentiated) but the mixer's applied collective
    and a velocity at :data:`DT_MAX_VELOCITY` (a DataFlash log), the velocity, for the thrust
    fit alone; else
    :class:`NoFlight`."""
    step = _step(tt(rates_s))
    if step <= DT_MAX:
        return rates_s, ""
    why = (f"body rates logged every {step:.3g} s, over the {DT_MAX:g} s (50 Hz) an "
           "identification needs")
    if applied_thrust and _step(tt(pos)) <= DT_MAX_VELOCITY * 1.01:
        return pos, why
    raise NoFlight(f"{name}: {why}")


def _gyro_lag(raw: RawLog, torque: np.ndarray, dt: float) -> tuple[np.ndarray, str]:
    """An ArduPilot DataFlash log's rates (RATE R/P/Y) are INS_GYRO_FILTER's output, a known
    2nd-order Butterworth low-pass H (LowPassFilter2p: about 11 ms of lag at 20 Hz): the
    commands go through the same H (the project's :class:`~smc_offboard.autopilots.
    ardupilot_atc.LowPass2p`, restarted after each gap), so that the measured w' = K H u - D w
    holds and the fit's lag is the actuator's alone. Else unchanged, with ""."""
    fc = raw.params.get("INS_GYRO_FILTER", 0.0) if raw.format == "dataflash" else 0.0
    if not fc > 0.0 or not len(torque):
        return torque, ""
    out = np.full_like(torque, np.nan)
    lpf, going = LowPass2p(fc), False
    for i in np.flatnonzero(np.all(np.isfinite(torque), axis=1)):
        if not going or not np.isfinite(out[i - 1, 0]):
            lpf.reset()
        out[i] = lpf.apply((torque[i, 0], torque[i, 1], torque[i, 2]), dt)
        going = True
    return out, (f"the commands through INS_GYRO_FILTER {fc:g} Hz (LowPassFilter2p), the lag "
                 "the logged rates have")


def _yaw_applied(raw: RawLog, cmd: Series | None, tg: np.ndarray,
                 tt: Callable[[Series], np.ndarray]) -> tuple[np.ndarray, str]:
    """(where ArduCopter's mixer applied the commanded yaw, how known): the project's model of
    AP_MotorsMatrix::output_armed_stabilizing (:func:`~smc_offboard.autopilots.ardupilot_atc.
    mix_plus`: yaw beyond the headroom left by roll, pitch and throttle is cut, all three axes
    scaled when the outputs do not fit) on the logged inputs (RATE ROut, POut, YOut, AOut) and
    state (MOTB ThrAvMx, the compensation gain, held), all times the gain. Empty and "" for a
    log without them or of a frame other than QUAD/PLUS."""
    mix = raw.series.get(MIXER_THRUST)
    if (cmd is None or mix is None or len(mix) < 8 or raw.params.get("FRAME_CLASS") != 1
            or raw.params.get("FRAME_TYPE") != 0):
        return np.ones(0, bool), ""
    c, tc, tm = cmd.cols, tt(cmd), tt(mix)
    avg, gain = (tracks.hold(tg, *_sorted_finite(tm, mix.cols[k]), age_s=0.2)
                 for k in ("avg_max", "gain"))
    frd = [_hold(tg, tc, v) * gain for v in (c["roll"], -c["pitch"], -c["yaw"], c["throttle"])]
    headroom = raw.params.get("MOT_YAW_HEADROOM", 200.0)
    ok = np.zeros(len(tg), bool)
    for i in np.flatnonzero(np.all(np.isfinite(np.column_stack((*frd, avg))), axis=1)):
        ok[i] = not mix_plus(frd[0][i], frd[1][i], frd[2][i], frd[3][i], avg[i] * gain[i],
                             headroom)[1].yaw
    return ok, (f"yaw where the mixer applied it ({np.mean(ok):.0%} of the log, "
                "AP_MotorsMatrix's headroom and scaling on RATE ROut/POut/YOut/AOut, MOTB "
                "ThrAvMx)")


def _rate_setpoint(raw: RawLog, tg: np.ndarray, tt: Callable[[Series], np.ndarray]) -> tuple[
        np.ndarray, str]:
    """The rate setpoint on the grid if the log has it at :data:`DT_MAX` or faster."""
    none = np.full((len(tg), 3), np.nan)
    s = _vehicle_series(raw, "rate_target")
    if s is None:
        return none, "none (no rate setpoint in the log): least squares"
    t = tt(s)
    if not float(np.median(np.diff(np.sort(t)))) <= DT_MAX:
        return none, "none (the rate setpoint is logged under 50 Hz): least squares"
    name = raw.names.get("rate_target", "ATTITUDE_TARGET body rates")
    return np.column_stack([_hold(tg, t, s.cols[c]) for c in ("p", "q", "r")]), name


#: A motor output this close to 0 or 1 is at its limit: the command is not what it gets.
MOTOR_EDGE = 0.02


def _unsaturated(raw: RawLog, tg: np.ndarray, tt: Callable[[Series], np.ndarray]) -> np.ndarray:
    m = _vehicle_series(raw, "motors")
    free = np.ones(len(tg), bool)
    if m is None:
        return free
    for col in m.cols.values():
        if np.count_nonzero(np.isfinite(col)) >= 8:
            v = _hold(tg, tt(m), col)
            with np.errstate(invalid="ignore"):
                free &= ~((v <= MOTOR_EDGE) | (v >= 1.0 - MOTOR_EDGE))
    return free
