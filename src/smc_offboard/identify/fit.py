"""Least squares with standard errors (numpy only) and the per-axis models of an identification.

Each model is linear in its coefficients once the actuator's lag is fixed:

* rotation, per body axis i: ``omega_i' = K_i u~_i - D_i omega_i + c_i``, ``u~`` the normalised
  torque command delayed by ``delay`` and lagged first-order by ``tau`` (the motors);
* thrust: ``f_z = K_T t~ + K_2 t~^2 - D_z v_z`` (body z specific force, ``t~`` the collective
  through the same delay and lag);
* translation, body x and y: ``f_i = -D_i v_i (- Q_i v_i |v_i|) + c_i``.

Derivatives come from central differences; both sides pass the same centred moving average
(:data:`SMOOTH_S`), which keeps the linear relation and removes the differentiation's noise.
``tau`` and ``delay`` are found on a grid (the roll and pitch residuals together), ``tau``
refined by a parabola through the profile, its standard error from the profile's curvature.
Standard errors of the coefficients are the ordinary ones, ``s^2 (X'X)^-1``, scaled by
``sqrt(n / n_eff)``: residuals of smoothed signals are correlated, ``n_eff = n (1 - r) /
(1 + r)`` with ``r`` their lag-one autocorrelation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

SMOOTH_S = 0.08
#: The instruments' extra delay (s): past the smoothing's reach into the gyro noise.
IV_SHIFT_S = 0.02
#: An instrument this weakly correlated with the command is no instrument: least squares.
MIN_IV_CORR = 0.3
#: Body rates noisier than this (rad/s, white part) get the instruments (PX4 SIH: 0.029; the
#: ArduCopter SITL 0.009, the built-in SITL under px4-ekf 0.010, ideal 0.001).
IV_NOISE_RAD_S = 0.02
TAU_GRID_S = np.arange(0.0, 0.2001, 0.0025)
MAX_DELAY_S = 0.08
#: Commands at or beyond this fraction of full scale may be saturated: left out.
SATURATED = 0.95


@dataclass(frozen=True)
class LinearFit:
    beta: np.ndarray
    se: np.ndarray
    rss: float
    n: int
    n_eff: float
    r2: float
    predicted: np.ndarray
    measured: np.ndarray


def lstsq(x: np.ndarray, y: np.ndarray) -> LinearFit:
    """``y = x beta`` by least squares, with standard errors (see the module docstring)."""
    n, k = x.shape
    beta, *_ = np.linalg.lstsq(x, y, rcond=None)
    pred = x @ beta
    rss, n_eff, r2 = _residuals(y, pred, k)
    try:
        cov = rss / max(n - k, 1) * np.linalg.inv(x.T @ x) * (n / n_eff)
        se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    except np.linalg.LinAlgError:
        se = np.full(k, np.inf)
    return LinearFit(beta, se, rss, n, n_eff, r2, pred, y)


def _residuals(y: np.ndarray, pred: np.ndarray, k: int) -> tuple[float, float, float]:
    """The residual sum of squares, the effective sample count (AR(1) of the residuals:
    n (1 - r1) / (1 + r1), at least k + 1) and r^2 of a fit of ``k`` coefficients."""
    n = len(y)
    res = y - pred
    rss = float(res @ res)
    r1 = float(np.corrcoef(res[:-1], res[1:])[0, 1]) if n > 3 and np.std(res) > 0 else 0.0
    r1 = min(max(r1, 0.0), 0.999)
    tss = float(np.sum((y - y.mean()) ** 2))
    return rss, max(n * (1.0 - r1) / (1.0 + r1), k + 1.0), 1.0 - rss / tss if tss > 0 else 0.0


def iv_fit(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> LinearFit:
    """``y = x beta`` by instrumental variables ``z`` (as many columns as ``x``): beta =
    (Z'X)^-1 Z'y, covariance s^2 (Z'X)^-1 Z'Z (X'Z)^-1 scaled as :func:`lstsq`'s."""
    n, k = x.shape
    zx = z.T @ x
    beta = np.linalg.solve(zx, z.T @ y)
    pred = x @ beta
    rss, n_eff, r2 = _residuals(y, pred, k)
    inv = np.linalg.inv(zx)
    cov = rss / max(n - k, 1) * inv @ (z.T @ z) @ inv.T * (n / n_eff)
    return LinearFit(beta, np.sqrt(np.clip(np.diag(cov), 0.0, None)), rss, n, n_eff, r2, pred, y)


def smooth(y: np.ndarray, dt: float, width_s: float = SMOOTH_S) -> np.ndarray:
    """Centred moving average over ``width_s`` (odd width >= 3), edges kept short."""
    w = max(3, int(round(width_s / dt)) | 1)
    k = np.ones(w) / w
    return np.convolve(y, k, mode="same")


def edge(dt: float) -> int:
    """Samples cut at each end of a run (the moving average's and the lag's start)."""
    return max(3, int(round(SMOOTH_S / dt)) | 1) + int(round(MAX_DELAY_S / dt)) + 2


def lagged(u: np.ndarray, taus: np.ndarray, dt: float) -> np.ndarray:
    """``u`` through first-order lags of each ``tau`` (rows), started at ``u[0]``."""
    a = np.where(taus > 0.0, np.exp(-dt / np.maximum(taus, 1e-12)), 0.0)
    out = np.empty((len(taus), len(u)))
    y = np.full(len(taus), u[0])
    for i, v in enumerate(u):
        y = a * y + (1.0 - a) * v
        out[:, i] = y
    return out


def delayed(y: np.ndarray, k: int) -> np.ndarray:
    """``y`` shifted later by ``k`` samples (the first ones repeat)."""
    if k <= 0:
        return y
    return np.concatenate((np.full(k, y[0]), y[:-k]))


@dataclass(frozen=True)
class AxisRows:
    """One rotational axis over every run: derivative, rate and the lagged commands per tau
    (rows), already smoothed and cut to the usable samples."""

    wdot: np.ndarray
    w: np.ndarray
    u_tau: list[np.ndarray]  # per run: (taus, n_run) lagged, smoothed, not yet delayed
    keep: list[np.ndarray]  # per run: usable sample indices
    spans: list[tuple[int, int]]  # per run: its grid indices


#: Actuator models: ``thrust``, each command lagged as it is (PX4 SIH: SIH_T_TAU on each
#: rotor's thrust, linear in its command); ``rotor``, the rotor speeds lagged (the project's
#: plant, :mod:`smc_offboard.model.actuators`): the commands mixed to the "+" rotors'
#: normalised Omega^2 (:mod:`smc_offboard.model.allocation`), clipped to [0, 1], square-rooted,
#: lagged, squared and mixed back. The one that fits the roll and pitch better is taken.
ACTUATOR_MODELS = ("thrust", "rotor")


def _plus_rotors(thr: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Normalised Omega^2 of the "+" rotors 1-4 (rows) for collective ``thr`` and FLU ``u``."""
    ux, uy, uz = u[:, 0], u[:, 1], u[:, 2]
    return np.vstack((thr + 0.5 * (ux - uz), thr - 0.5 * (uy - uz), thr - 0.5 * (ux + uz),
                      thr + 0.5 * (uy + uz)))


def lag_commands(thrust: np.ndarray, torque: np.ndarray, a: int, b: int, dt: float,
                 model: str) -> np.ndarray | None:
    """(thrust, roll, pitch, yaw) of one run through each lag of the grid: (4, taus, n); None
    when a command is not finite there (``rotor`` needs the collective too)."""
    thr, u = thrust[a:b], torque[a:b]
    if not np.all(np.isfinite(u)) or (model == "rotor" and not np.all(np.isfinite(thr))):
        return None
    if model == "thrust":
        thr = np.nan_to_num(thr, nan=0.0)
        return np.array([lagged(c, TAU_GRID_S, dt) for c in (thr, u[:, 0], u[:, 1], u[:, 2])])
    speed = np.sqrt(np.clip(_plus_rotors(thr, u), 0.0, 1.0))
    s1, s2, s3, s4 = (lagged(w, TAU_GRID_S, dt) ** 2 for w in speed)
    return np.array([(s1 + s2 + s3 + s4) / 4, s1 - s3, s4 - s2, (s2 + s4 - s1 - s3) / 2])


def rotation_rows(rates: np.ndarray, u: np.ndarray, lags: list[np.ndarray | None],
                  axis: int, runs: list[tuple[int, int]], dt: float,
                  free: np.ndarray) -> AxisRows | None:
    """Rows of one axis where ``free`` (no motor at a limit), its lagged commands from
    ``lags`` (:func:`lag_commands` per run); None without finite commands."""
    cut = edge(dt)
    wdot, w, u_tau, keep, spans = [], [], [], [], []
    for (a, b), lag in zip(runs, lags, strict=True):
        ur, wr = u[a:b], rates[a:b]
        if b - a <= 2 * cut or lag is None:
            continue
        idx = np.arange(cut, b - a - cut)
        idx = idx[(np.abs(ur[idx]) < SATURATED) & free[a:b][idx]]
        wd = smooth(np.gradient(wr, dt), dt)
        wdot.append(wd[idx])
        w.append(smooth(wr, dt)[idx])
        u_tau.append(np.array([smooth(row, dt) for row in lag[1 + axis]]))
        keep.append(idx)
        spans.append((a, b))
    if not keep or sum(len(k) for k in keep) < 50:
        return None
    return AxisRows(np.concatenate(wdot), np.concatenate(w), u_tau, keep, spans)


def lagged_u(rows: AxisRows, i_tau: int, k_delay: int) -> np.ndarray:
    return np.concatenate([delayed(ut[i_tau], k_delay)[kp] for ut, kp in zip(
        rows.u_tau, rows.keep, strict=True)])


def axis_fit(rows: AxisRows, i_tau: int, k_delay: int) -> LinearFit:
    """``omega' = K u~ + b omega + c`` at grid point (tau, delay)."""
    u = lagged_u(rows, i_tau, k_delay)
    x = np.column_stack((u, rows.w, np.ones(len(u))))
    return lstsq(x, rows.wdot)


def instruments(rows: AxisRows, sp: np.ndarray, lag: LagEstimate,
                dt: float) -> np.ndarray | None:
    """The rate setpoint ``sp`` (one axis, whole grid) through the identified lag and a further
    :data:`IV_SHIFT_S`, and as it is, smoothed, on ``rows``' samples (with a constant): what
    drives the commands but not the gyro's noise. None where it is missing."""
    z1, z2 = [], []
    for (a, b), kp in zip(rows.spans, rows.keep, strict=True):
        s = sp[a:b]
        if not np.all(np.isfinite(s[kp])):
            return None
        s = np.nan_to_num(s)
        lagged_sp = lagged(s, np.array([max(lag.tau_s, 0.0)]), dt)[0]
        z1.append(delayed(smooth(lagged_sp, dt), lag.k_delay + int(round(IV_SHIFT_S / dt)))[kp])
        z2.append(smooth(s, dt)[kp])
    z = np.column_stack((np.concatenate(z1), np.concatenate(z2), np.ones(len(rows.w))))
    return z if np.all(np.std(z[:, :2], axis=0) > 0) else None


def axis_rss(rows: AxisRows, i_tau: int, kmax: int) -> np.ndarray:
    """The residual sum of squares of :func:`axis_fit` for every delay 0..``kmax`` samples at
    one lag (normal equations, all delays at once: the profile's)."""
    ks = np.arange(kmax + 1)[:, None]
    u = np.concatenate([ut[i_tau][np.maximum(kp[None, :] - ks, 0)] for ut, kp in zip(
        rows.u_tau, rows.keep, strict=True)], axis=1)  # (delays, n)
    w, y = rows.w, rows.wdot
    n = float(len(w))
    # einsum, not BLAS: OpenBLAS's threads on a busy machine cost 3x the work itself
    su, uu = u.sum(axis=1), np.einsum("kn,kn->k", u, u)
    uw, uy = np.einsum("kn,n->k", u, w), np.einsum("kn,n->k", u, y)
    sw, sy = w.sum(), y.sum()
    ww, wy, yy = (float(np.einsum("n,n->", a, b)) for a, b in ((w, w), (w, y), (y, y)))
    out = np.full(kmax + 1, math.inf)
    for k in range(kmax + 1):
        g = np.array([[uu[k], uw[k], su[k]], [uw[k], ww, sw], [su[k], sw, n]])
        r = np.array([uy[k], wy, sy])
        try:
            out[k] = yy - np.linalg.solve(g, r) @ r
        except np.linalg.LinAlgError:
            pass
    return out


@dataclass(frozen=True)
class LagEstimate:
    tau_s: float
    tau_se: float
    delay_s: float
    i_tau: int
    k_delay: int
    profile: np.ndarray  # objective per tau at the best delay
    rss: float  # the axes' residual sum of squares there (to compare actuator models)


def lag_profile(axes: list[AxisRows], dt: float) -> LagEstimate:
    """The (tau, delay) of the axes together: each axis's RSS over its noise variance."""
    kmax = max(0, int(round(MAX_DELAY_S / dt)))
    score = np.zeros((len(TAU_GRID_S), kmax + 1))
    total = np.zeros_like(score)
    for rows in axes:
        rss = np.array([axis_rss(rows, i, kmax) for i in range(len(TAU_GRID_S))])
        bi, bk = np.unravel_index(int(np.argmin(rss)), rss.shape)
        best = axis_fit(rows, int(bi), int(bk))
        score += rss / (best.rss / best.n_eff)
        total += rss
    i, k = np.unravel_index(int(np.argmin(score)), score.shape)
    prof = score[:, k]
    tau, se = float(TAU_GRID_S[i]), math.inf
    if 0 < i < len(prof) - 1:
        y0, y1, y2 = prof[i - 1], prof[i], prof[i + 1]
        h = TAU_GRID_S[1] - TAU_GRID_S[0]
        curv = (y0 - 2 * y1 + y2) / (h * h)
        if curv > 0:
            tau = float(TAU_GRID_S[i] + 0.5 * h * (y0 - y2) / (y0 - 2 * y1 + y2))
            se = math.sqrt(2.0 / curv)
    elif i == 0 and len(prof) > 1:  # at the bound: how far up tau may go (one-sided)
        h = TAU_GRID_S[1] - TAU_GRID_S[0]
        slope = max((prof[1] - prof[0]) / h, 1e-12)
        se = 1.0 / slope  # the objective rises by 1 (one sigma^2 unit) over this
    return LagEstimate(tau, se, k * dt, int(i), int(k), prof, float(total[i, k]))


def lagged_thrust(n: int, runs: list[tuple[int, int]], lags: list[np.ndarray | None],
                  lag: LagEstimate) -> np.ndarray:
    """The collective through the identified lag and delay on the whole grid (NaN where no
    run has it)."""
    out = np.full(n, np.nan)
    for (a, b), cmd in zip(runs, lags, strict=True):
        if cmd is not None:
            out[a:b] = delayed(cmd[0][lag.i_tau], lag.k_delay)
    return out


def body_z(euler: np.ndarray) -> np.ndarray:
    """The body z axis in ENU (rows), from ZYX Euler angles."""
    phi, th, psi = euler[:, 0], euler[:, 1], euler[:, 2]
    return np.column_stack((np.cos(psi) * np.sin(th) * np.cos(phi) + np.sin(psi) * np.sin(phi),
                            np.sin(psi) * np.sin(th) * np.cos(phi) - np.cos(psi) * np.sin(phi),
                            np.cos(th) * np.cos(phi)))


def body_axes(euler: np.ndarray) -> np.ndarray:
    """R (n, 3, 3), body FLU -> ENU, from ZYX Euler angles."""
    phi, th, psi = euler[:, 0], euler[:, 1], euler[:, 2]
    cf, sf, ct, st, cp, sp = (np.cos(phi), np.sin(phi), np.cos(th), np.sin(th), np.cos(psi),
                              np.sin(psi))
    r = np.empty((len(phi), 3, 3))
    r[:, 0] = np.column_stack((cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf))
    r[:, 1] = np.column_stack((sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf))
    r[:, 2] = np.column_stack((-st, ct * sf, ct * cf))
    return r


def specific_force(vel: np.ndarray, euler: np.ndarray, g: float, dt: float,
                   width_s: float = SMOOTH_S) -> tuple[np.ndarray, np.ndarray]:
    """(body specific force, body velocity), both (n, 3) and smoothed over ``width_s`` (that
    of the rotation by default)."""
    acc = np.column_stack([smooth(np.gradient(vel[:, j], dt), dt, width_s) for j in range(3)])
    acc[:, 2] += g
    r = body_axes(euler)
    f = np.einsum("nji,nj->ni", r, acc)
    vb = np.einsum("nji,nj->ni", r, np.column_stack([smooth(vel[:, j], dt, width_s)
                                                      for j in range(3)]))
    return f, vb
