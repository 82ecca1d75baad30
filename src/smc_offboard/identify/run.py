"""One identification of a log's flying runs (:func:`identify`): the actuator lag and the
rotation per axis, then the thrust and the translational drag (models in :mod:`.fit`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from smc_offboard.identify import fit
from smc_offboard.identify.data import FlightData
from smc_offboard.identify.model import Estimate, Identified

#: An axis needs this much flying with commands (s) to be fitted at all.
MIN_AXIS_S = 3.0
#: Drag is fitted only when the body speed spreads this much (m/s std).
MIN_SPEED_STD = 0.3
#: Against a thrust known only at its own (slower) samples, the specific force at each is the
#: velocity's derivative over this window (one step of a 50 Hz velocity, e.g. XKF1; two steps
#: of a slower one), not
#: :data:`fit.SMOOTH_S`: a longer mean of a thrust that changes within it biases the slope low.
SAMPLED_FORCE_S = 0.02


def _rows(d: FlightData, lags: list[np.ndarray | None]) -> list[fit.AxisRows | None]:
    return [fit.rotation_rows(d.rates[:, i], d.torque[:, i], lags, i, d.runs, d.dt,
                              d.free_axis(i))
            for i in range(3)]


@dataclass
class Actuator:
    """The actuator model that fits best, its lag and the commands through it."""

    model: str
    lag: fit.LagEstimate
    lags: list[np.ndarray | None]
    rows: list[fit.AxisRows | None]


def _actuator(d: FlightData) -> tuple[Actuator | None, list[fit.AxisRows | None]]:
    """The best of :data:`fit.ACTUATOR_MODELS` on roll and pitch (None: neither usable), and
    the rows of the linear one (to say why an axis is missing)."""
    best: Actuator | None = None
    first: list[fit.AxisRows | None] = [None, None, None]
    for i, model in enumerate(fit.ACTUATOR_MODELS):
        lags = [fit.lag_commands(d.thrust, d.torque, a, b, d.dt, model) for a, b in d.runs]
        rows = _rows(d, lags)
        if i == 0:
            first = rows
        usable = [r for r in rows[:2] if r is not None and _enough(r, d.dt)]
        if not usable:
            continue
        lag = fit.lag_profile(usable, d.dt)
        if best is None or lag.rss < best.lag.rss:
            best = Actuator(model, lag, lags, rows)
    return best, first


def _enough(rows: fit.AxisRows | None, dt: float) -> bool:
    return rows is not None and len(rows.wdot) * dt >= MIN_AXIS_S


def _rotation(d: FlightData, out: Identified) -> Actuator | None:
    if d.rates_why:
        for ax in "xyz":
            out.missing[f"torque_eff_{ax}"] = d.rates_why
        out.missing["tau"] = d.rates_why
        return None
    act, rows = _actuator(d)
    seg = d.segment_text()
    src = f"{d.sources['torque']} vs {d.sources['rates']}"
    if act is None:
        for i, ax in enumerate("xyz"):
            out.missing[f"torque_eff_{ax}"] = (
                "no normalised torque commands in the log" if rows[i] is None
                else f"under {MIN_AXIS_S:g} s of flight with torque commands")
        out.missing["tau"] = "needs the roll or pitch fit"
        return None
    lag, rows = act.lag, act.rows
    d.sources["actuator model"] = ("rotor speeds lagged ('+' rotors)" if act.model == "rotor"
                                   else "each command lagged as it is")
    out.estimates["tau"] = Estimate(lag.tau_s, lag.tau_se, seg, "roll and pitch torque fits, "
                                    f"profile over the lag ({act.model} model)")
    out.estimates["delay"] = Estimate(lag.delay_s, d.dt, seg, "the same, grid of one sample")
    for i, ax in enumerate("xyz"):
        r = rows[i]
        if r is None or not _enough(r, d.dt):
            out.missing[f"torque_eff_{ax}"] = (
                "no normalised torque commands" if r is None
                else f"under {MIN_AXIS_S:g} s of flight with torque commands")
            continue
        f, how = _axis(d, r, lag, i)
        out.estimates[f"torque_eff_{ax}"] = Estimate(float(f.beta[0]), float(f.se[0]), seg,
                                                     f"{src}, {how} (r^2 {f.r2:.3f}, n {f.n})",
                                                     f.r2)
        out.estimates[f"damping_{ax}"] = Estimate(-float(f.beta[1]), float(f.se[1]), seg,
                                                  "the same fit's rate term", f.r2)
        out.figures[f"rotation_{ax}"] = (f.measured, f.predicted, "rad/s^2")
    r2 = min((out.estimates[k].r2 for k in ("torque_eff_x", "torque_eff_y")
              if k in out.estimates), default=0.0)
    for k in ("tau", "delay"):
        out.estimates[k] = replace(out.estimates[k], r2=r2)
    return act


def _axis(d: FlightData, rows: fit.AxisRows, lag: fit.LagEstimate, i: int) -> tuple[
        fit.LinearFit, str]:
    """The axis's fit at the identified lag: with noisy body rates (the gyro's noise, fed back
    by the rate loop into the commands, biases least squares low: PX4 SIH 3-8 %), instrumental
    variables on the rate setpoint when the log has one that drives the commands; else least
    squares (the efficient one without that noise)."""
    ls = fit.axis_fit(rows, lag.i_tau, lag.k_delay)
    noise = d.rate_noise()
    if noise <= fit.IV_NOISE_RAD_S:
        return ls, f"least squares (rate noise {noise:.3g} rad/s)"
    z = fit.instruments(rows, d.rate_sp[:, i], lag, d.dt)
    if z is None:
        return ls, f"least squares (rate noise {noise:.3g} rad/s, no rate setpoint)"
    x = np.column_stack((fit.lagged_u(rows, lag.i_tau, lag.k_delay), rows.w, np.ones(len(rows.w))))
    if abs(np.corrcoef(z[:, 0], x[:, 0])[0, 1]) < fit.MIN_IV_CORR:
        return ls, "least squares (the rate setpoint hardly drives the commands)"
    return fit.iv_fit(x, rows.wdot, z), (f"instrumental variables on the rate setpoint (rate "
                                         f"noise {noise:.3g} rad/s)")


def _stack(d: FlightData, cols: list[np.ndarray]) -> tuple[list[np.ndarray], int]:
    """The flying, finite, unsaturated rows of ``cols`` (cut at each run's edges)."""
    cut = fit.edge(d.dt)
    idx = np.concatenate([np.arange(a + cut, b - cut) for a, b in d.runs if b - a > 2 * cut]
                         or [np.zeros(0, int)])
    ok = (np.all([np.isfinite(c[idx]) for c in cols], axis=0) & d.free[idx] if len(idx)
          else np.zeros(0, bool))
    return [c[idx][ok] for c in cols], int(np.count_nonzero(ok))


def _thrust(d: FlightData, act: Actuator | None, g: float, out: Identified,
            f_body: np.ndarray, v_body: np.ndarray) -> None:
    if not np.any(np.isfinite(d.thrust)):
        out.missing["thrust_eff"] = "no collective thrust command in the log"
        return
    thr = d.thrust
    if not d.thrust_step:  # a sampled thrust is the applied one at its instant: taken as it is
        if act is not None:
            thr = np.where(np.isfinite(d.thrust), fit.lagged_thrust(
                len(d.thrust), d.runs, act.lags, act.lag), np.nan)
        thr = fit.smooth(np.nan_to_num(thr), d.dt) * np.where(np.isfinite(thr), 1.0, np.nan)
    _fit_thrust(d, g, out, thr, f_body, v_body)


def _fit_thrust(d: FlightData, g: float, out: Identified, thr: np.ndarray, f_body: np.ndarray,
                v_body: np.ndarray) -> None:
    """f_z = K t - k_z v_z (and the quadratic curve) over the flying, unsaturated samples."""
    (t, fz, vz), n = _stack(d, [thr, f_body[:, 2], v_body[:, 2]])
    ok = (t > 1.0 - fit.SATURATED) & (t < fit.SATURATED)
    t, fz, vz = t[ok], fz[ok], vz[ok]
    if len(t) * (d.thrust_step or d.dt) < MIN_AXIS_S:
        out.missing["thrust_eff"] = f"under {MIN_AXIS_S:g} s of flight with thrust commands"
        return
    seg = d.segment_text()
    lin = fit.lstsq(np.column_stack((t, vz)), fz)
    k, se = float(lin.beta[0]), float(lin.se[0])
    out.estimates["thrust_eff"] = Estimate(k, se, seg, f"{d.sources['thrust']} vs d/dt "
                                           f"{d.sources['velocity']} (r^2 {lin.r2:.3f}, n "
                                           f"{lin.n})", lin.r2)
    out.estimates["hover_fraction"] = Estimate(g / k, g * se / k**2, seg, "g / thrust_eff",
                                               lin.r2)
    out.estimates["drag_z"] = Estimate(-float(lin.beta[1]), float(lin.se[1]), seg,
                                       "the thrust fit's vertical velocity term", lin.r2)
    out.figures["thrust"] = (lin.measured, lin.predicted, "m/s^2")
    quad = fit.lstsq(np.column_stack((t, t * t, vz)), fz)
    if abs(quad.beta[1]) > 2 * quad.se[1] and np.ptp(t) > 0.05:
        a, b = float(quad.beta[1]), float(quad.beta[0])
        root = (-b + math.sqrt(max(b * b + 4 * a * g, 0.0))) / (2 * a) if a else g / b
        out.estimates["thrust_curve_quadratic"] = Estimate(a, float(quad.se[1]), seg,
                                                           "f = K1 t + K2 t^2 (K2)", quad.r2)
        out.estimates["hover_fraction_curve"] = Estimate(root, out.estimates[
            "hover_fraction"].se, seg, "root of the quadratic thrust curve", quad.r2)


def _drag(d: FlightData, out: Identified, f_body: np.ndarray, v_body: np.ndarray) -> None:
    seg = d.segment_text()
    for i, ax in enumerate("xy"):
        (f, v), n = _stack(d, [f_body[:, i], v_body[:, i]])
        if n * d.dt < MIN_AXIS_S or np.std(v) < MIN_SPEED_STD:
            out.missing[f"drag_{ax}"] = (f"the body {ax} speed spreads {np.std(v):.2g} m/s "
                                         f"(std), under the {MIN_SPEED_STD:g} m/s a drag fit "
                                         "needs" if n else "no velocity in the flight")
            continue
        lin = fit.lstsq(np.column_stack((v, np.ones(n))), f)
        out.estimates[f"drag_{ax}"] = Estimate(-float(lin.beta[0]), float(lin.se[0]), seg,
                                               f"body {ax} specific force vs velocity "
                                               f"(r^2 {lin.r2:.3f})", lin.r2)


def identify(d: FlightData, g: float) -> Identified:
    """Every estimate the flight supports, and what it does not."""
    out = Identified()
    act = _rotation(d, out)
    if np.any(np.all(np.isfinite(d.vel), axis=1)):
        bad = ~np.all(np.isfinite(d.vel), axis=1)
        f_body, v_body = fit.specific_force(np.nan_to_num(d.vel), d.euler, g, d.dt)
        f_body[bad], v_body[bad] = np.nan, np.nan
        f_thr, v_thr = f_body, v_body
        if d.thrust_step:
            f_thr, v_thr = fit.specific_force(np.nan_to_num(d.vel), d.euler, g, d.dt,
                                              max(SAMPLED_FORCE_S, 2.0 * d.vel_step))
            f_thr[bad], v_thr[bad] = np.nan, np.nan
        _thrust(d, act, g, out, f_thr, v_thr)
        _drag(d, out, f_body, v_body)
    else:
        out.missing["thrust_eff"] = "no velocity in the log"
    for name in ("hover_fraction", "drag_z"):
        if name not in out.estimates and "thrust_eff" in out.missing:
            out.missing[name] = out.missing["thrust_eff"]
    return out
