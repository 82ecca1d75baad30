"""An autopilot's state estimate against its simulator's ground truth: per-axis error statistics
and the :class:`~smc_offboard.conditions.schema.EstimateConditions` values that reproduce them.

Pure functions on arrays (no I/O): :mod:`smc_offboard.logs.estimate_logs` reads the logs. Every
series is in the paper's frames (ENU world, FLU body, ZYX Euler of FLU w.r.t. ENU) and SI units.
The error ``e = estimate - truth`` is taken on a uniform grid over one window; per axis:

* ``mean`` (the constant offset), ``std``, ``rms``;
* ``tau_s``: the correlation time, the first lag where the autocorrelation of ``e - mean``
  falls below 1/e;
* ``white``: the std of the residual after a 0.5 s centred moving average (half a window cut
  at each end), the part of the error that changes from sample to sample.

The schema's model is white noise ``sigma`` plus a first-order Gauss-Markov bias of time
constant ``tau`` whose stationary std is ``walk * sqrt(tau / 2)``. So ``*_sigma_*`` are the
white parts, ``bias_time_constant_s`` the median ``tau_s`` of position, velocity and attitude,
and ``walk = sqrt(std^2 - white^2) * sqrt(2 / tau)`` with that one ``tau``: the model's total
std then equals the measured one (``std`` alone would count the white part twice, which
matters only for the rates, whose error is nearly all white).

Apart from the truth, :func:`inconsistency` measures the estimate against itself: per ENU axis
``eps = v_est - d(p_est)/dt``, the estimated velocity against the rate of the estimated
position (zero on the truth). An offboard controller that feeds back both sees it as tracking
error the estimate cannot explain.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from smc_offboard.logs.frames_np import wrap_pi

#: The moving-average window (s) whose residual is the white part.
WHITE_WINDOW_S = 0.5
#: The moving average (s) both signals of the inconsistency pass before its std.
INCONSISTENCY_WINDOW_S = 0.5
#: Quantities, their axes and whether they are angles (wrapped to (-pi, pi]).
AXES = {"pos": ("x", "y", "z"), "vel": ("x", "y", "z"), "att": ("roll", "pitch", "yaw"),
        "rate": ("p", "q", "r")}
ANGLES = {"att"}
#: Schema field names per quantity: white part, bias walk, constant offset.
SCHEMA_FIELDS = {"pos": ("pos_sigma_m", "pos_bias_walk_m_sqrt_s", "pos_offset_m"),
                 "vel": ("vel_sigma_m_s", "vel_bias_walk_m_s_sqrt_s", "vel_offset_m_s"),
                 "att": ("att_sigma_rad", "att_bias_walk_rad_sqrt_s", "att_offset_rad"),
                 "rate": ("rate_sigma_rad_s", "rate_bias_walk_rad_s_sqrt_s", None)}
#: The quantities whose correlation times give the one ``bias_time_constant_s``.
TAU_FROM = ("pos", "vel", "att")


@dataclass(frozen=True)
class AxisError:
    """Statistics of one axis' error (the quantity's unit; ``tau_s`` in s)."""

    mean: float
    std: float
    rms: float
    tau_s: float
    white: float
    samples: int

    def as_dict(self) -> dict[str, float | int]:
        return asdict(self)


def corr_time(e: np.ndarray, dt: float) -> float:
    """First lag (s) where the autocorrelation of ``e - mean(e)`` drops below 1/e; NaN if it
    never does within the record, 0 for a constant error."""
    d = np.asarray(e, float) - np.mean(e)
    n = len(d)
    if n < 2 or np.std(d) <= 1e-12 * max(1.0, float(np.max(np.abs(e)))):
        return 0.0  # a constant (to rounding)
    f = np.fft.rfft(d, 2 * n)
    ac = np.fft.irfft(f * np.conj(f))[:n]
    below = np.flatnonzero(ac < math.exp(-1.0) * ac[0])
    return float(below[0] * dt) if len(below) else math.nan


def white_part(e: np.ndarray, dt: float, window_s: float = WHITE_WINDOW_S) -> float:
    """Std of ``e`` minus its centred moving average over ``window_s`` (ends cut)."""
    n = max(int(round(window_s / dt)), 1)
    r = e - np.convolve(e, np.ones(n) / n, mode="same")
    m = n // 2 + 1
    inner = r[m:-m]
    return float(np.std(inner)) if len(inner) > 1 else math.nan


def axis_error(e: np.ndarray, dt: float) -> AxisError:
    """The statistics of one axis' error sampled every ``dt`` s."""
    e = np.asarray(e, float)
    return AxisError(float(np.mean(e)), float(np.std(e)), float(np.sqrt(np.mean(e * e))),
                     corr_time(e, dt), white_part(e, dt), len(e))


def resample(t_to: np.ndarray, t: np.ndarray, y: np.ndarray, angle: bool = False) -> np.ndarray:
    """Columns ``y`` (n, k) at ``t_to`` by linear interpolation (angles unwrapped first and
    wrapped after)."""
    y = np.asarray(y, float).reshape(len(t), -1)
    cols = [np.interp(t_to, t, np.unwrap(c) if angle else c) for c in y.T]
    out = np.column_stack(cols)
    return wrap_pi(out) if angle else out


def mean_interval(t: np.ndarray, window: tuple[float, float]) -> float:
    """The mean sample interval (s) of times ``t`` inside ``window`` (a series published at
    jittered times keeps its rate)."""
    n = int(np.count_nonzero((t >= window[0]) & (t <= window[1])))
    return (window[1] - window[0]) / n if n > 1 else math.nan


def error_on_grid(window: tuple[float, float], t_est: np.ndarray, est: np.ndarray,
                  t_tru: np.ndarray, tru: np.ndarray, angle: bool = False,
                  dt: float | None = None) -> tuple[np.ndarray, float]:
    """``estimate - truth`` (n, k) over ``window`` and its sample interval. By default on the
    slower series' own samples (the faster one interpolated: no sample is invented, none
    smoothed), with their mean interval as ``dt``; with ``dt``, on a uniform grid of it."""
    a = max(window[0], t_est[0], t_tru[0])
    b = min(window[1], t_est[-1], t_tru[-1])
    if dt is None:
        slow = max((t_est, t_tru), key=lambda t: mean_interval(t, (a, b)))
        grid = slow[(slow >= a) & (slow <= b)]
        step = (grid[-1] - grid[0]) / (len(grid) - 1) if len(grid) > 2 else math.nan
    else:
        grid, step = (np.arange(a, b, dt) if b - a > 2 * dt else np.zeros(0)), dt
    if not len(grid) or not step > 0:
        return np.zeros((0, np.shape(est)[1])), math.nan
    e = resample(grid, t_est, est, angle) - resample(grid, t_tru, tru, angle)
    return (wrap_pi(e) if angle else e), float(step)


def quantity_error(e: np.ndarray, dt: float) -> list[AxisError]:
    """:func:`axis_error` of each column."""
    return [axis_error(e[:, i], dt) for i in range(e.shape[1])]


def bias_walk(a: AxisError, tau_s: float) -> float:
    """The Gauss-Markov walk whose stationary std, added to the white part, gives ``a.std``."""
    if not tau_s > 0 or not math.isfinite(tau_s):
        return 0.0
    slow = max(a.std ** 2 - a.white ** 2, 0.0)
    return math.sqrt(slow * 2.0 / tau_s)


def schema_values(errors: dict[str, list[AxisError]]) -> dict[str, float | list[float]]:
    """The ``EstimateConditions`` fields (and the constant offsets) from per-quantity errors;
    a quantity that was not measured gets no field."""
    taus = [a.tau_s for q in TAU_FROM for a in errors.get(q, []) if math.isfinite(a.tau_s)]
    tau = float(np.median(taus)) if taus else 0.0
    out: dict[str, float | list[float]] = {}
    for q, (sigma, walk, offset) in SCHEMA_FIELDS.items():
        if q not in errors:
            continue
        out[sigma] = [a.white for a in errors[q]]
        out[walk] = [bias_walk(a, tau) for a in errors[q]]
        if offset is not None:
            out[offset] = [a.mean for a in errors[q]]
    out["bias_time_constant_s"] = tau
    return out


def airborne_span(t_tru: np.ndarray, z_tru: np.ndarray, climb_m: float = 0.3,
                  settle_s: float = 1.0) -> tuple[float, float] | None:
    """From ``settle_s`` after the true height first rises ``climb_m`` above its first value
    to the last sample above it (take-off and touch-down left out); None if it never does."""
    up = np.flatnonzero(z_tru > z_tru[0] + climb_m)
    if not len(up):
        return None
    a, b = float(t_tru[up[0]]) + settle_s, float(t_tru[up[-1]])
    return (a, b) if b > a else None


def ground_span(t_tru: np.ndarray, z_tru: np.ndarray, climb_m: float = 0.1,
                margin_s: float = 1.0, length_s: float = 5.0) -> tuple[float, float] | None:
    """The last ``length_s`` on the ground before take-off: until ``margin_s`` before the true
    height first rises ``climb_m`` above its first value; None if it never does, or at once."""
    up = np.flatnonzero(z_tru > z_tru[0] + climb_m)
    if not len(up):
        return None
    b = float(t_tru[up[0]]) - margin_s
    a = max(float(t_tru[0]), b - length_s)
    return (a, b) if b > a else None


def ground_offset(span: tuple[float, float], t_est: np.ndarray, pos_est: np.ndarray,
                  t_tru: np.ndarray, pos_tru: np.ndarray) -> list[float] | None:
    """Mean ``estimate - truth`` (ENU x, y, z) over the estimate's samples in ``span``."""
    m = (t_est >= span[0]) & (t_est <= span[1])
    if not m.any():
        return None
    e = pos_est[m] - resample(t_est[m], t_tru, pos_tru)
    return [float(v) for v in e.mean(axis=0)]


Pair = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def measure(pairs: dict[str, Pair], window: tuple[float, float],
            dt: dict[str, float] | None = None) -> dict[str, tuple[list[AxisError], float]]:
    """Per quantity (``pos``, ``vel``, ``att``, ``rate``) of ``(t_est, est, t_truth, truth)``:
    the axes' errors over ``window`` and the grid interval used; quantities with fewer than
    two samples of the white part's window in ``window`` are left out."""
    out = {}
    for q, (t_est, est, t_tru, tru) in pairs.items():
        e, step = error_on_grid(window, t_est, est, t_tru, tru, q in ANGLES,
                                None if dt is None else dt.get(q))
        if len(e) * step > 2 * WHITE_WINDOW_S:
            out[q] = (quantity_error(e, step), step)
    return out


@dataclass(frozen=True)
class Inconsistency:
    """The estimate's self-inconsistency ``v_est - d(p_est)/dt`` per ENU axis (m/s)."""

    mean: list[float]
    std: list[float]
    dt_s: float
    window_s: float
    samples: int


def inconsistency(window: tuple[float, float], t_p: np.ndarray, p: np.ndarray,
                  t_v: np.ndarray, v: np.ndarray,
                  window_s: float = INCONSISTENCY_WINDOW_S) -> Inconsistency | None:
    """``eps = v_est - d(p_est)/dt`` of estimated positions ``p`` (n, 3) and velocities ``v``
    over ``window``; None if it is shorter than two ``window_s``.

    Both are put on a uniform grid from the window's start to its end (linear interpolation,
    the step the position's mean sample interval in the window: its own samples when they are
    evenly spaced), and ``V`` is the running integral of ``v`` by the trapezoid rule. Then

    * ``mean`` = ``(V(end) - V(start)) / T - (p(end) - p(start)) / T``: the time mean of
      ``v_est`` minus the net displacement over the window's length ``T``, exactly the time
      mean of ``eps``;
    * ``std`` = the std over the window of the same difference on every ``window_s`` span
      ``[t, t + W]`` of the grid (``W`` = ``window_s`` rounded to whole steps):
      ``(V(t + W) - V(t)) / W - (p(t + W) - p(t)) / W``. That is the ``W`` moving average of
      ``v_est`` minus the derivative of the ``W`` moving average of ``p_est``, i.e. ``eps``
      through a boxcar of ``W``: gain 1/sqrt(2) at 0.443 / W (0.89 Hz for 0.5 s), zero at
      1 / W (2 Hz), side lobes at most 0.22 above it. No derivative of raw samples is taken, so the
      figure holds only the slow part of ``eps`` that a position loop tracks. A full-band
      ``eps`` (``np.gradient`` of the samples) is larger by its part above about 1 Hz: on the
      PX4 SIH rates-viviani flight's scored phase 0.153 / 0.374 / 0.143 m/s (x / y / z, from
      the tlog's controller state on a 4 ms grid), 0.128 / 0.363 / 0.117 through the same
      0.5 s boxcar, which is what this gives from the ULog over that phase.
    """
    a = max(window[0], t_p[0], t_v[0])
    b = min(window[1], t_p[-1], t_v[-1])
    step = mean_interval(t_p, (a, b))
    if not b - a >= 2 * window_s or not step > 0:
        return None
    n = int(round((b - a) / step))
    grid = np.linspace(a, b, n + 1)
    h = (b - a) / n
    pg, vg = resample(grid, t_p, p), resample(grid, t_v, v)
    vint = np.vstack([np.zeros((1, vg.shape[1])),
                      np.cumsum(0.5 * (vg[1:] + vg[:-1]) * h, axis=0)])
    span = b - a
    mean = (vint[-1] - (pg[-1] - pg[0])) / span
    k = max(int(round(window_s / h)), 1)
    w = k * h
    slow = ((vint[k:] - vint[:-k]) - (pg[k:] - pg[:-k])) / w
    return Inconsistency([float(x) for x in mean], [float(x) for x in slow.std(axis=0)],
                         float(h), float(w), len(grid))
