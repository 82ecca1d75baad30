"""The state estimate a controller sees: the true state, delayed by the estimator's lag, plus
per-axis white noise, a random-walk bias and a constant offset (an EKF output as its logs show
it). No I/O.

Noise is drawn once per :meth:`EstimateModel.estimate` call (one estimate per consumer sample:
the onboard loops' or the telemetry stream's rate), the bias walks by ``walk * sqrt(dt)`` between
calls, so its standard deviation after t seconds is ``walk * sqrt(t)``; with a time constant
tau it is a Gauss-Markov process ``b' = -b / tau + walk * n``, started in its stationary
distribution (std ``walk * sqrt(tau / 2)``) and stepped exactly. With ``bias_order`` 2 the walk
passes two first-order stages of the same tau, S(w) ~ 1 / (1 + w^2 tau^2)^2 (the first stage's
std sqrt 2 times, the output's the same ``walk * sqrt(tau / 2)``): an error as smooth as an EKF's
output, whose derivative has a std of about std / tau instead of growing as 1 / sqrt(dt).
``euler_rates`` (the "measured" Euler rates) are the true ones, delayed, plus the body-rate noise.
With ``replay`` a recorded flight's error (:mod:`smc_offboard.conditions.replay`), aligned at
this flight's take-off, is added to the bias: the random parts of such a file are zero.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any, NamedTuple

import numpy as np

from smc_offboard.conditions.replay import ReplayClock, load_series
from smc_offboard.conditions.schema import EstimateConditions
from smc_offboard.core.frames import wrap_pi
from smc_offboard.core.types import Vec3, VehicleState

#: a truth this close after the lag counts as old enough (float times of a grid)
LAG_SLACK_S = 1e-12


def lag_passed(t_next: float, t_now: float, lag_s: float) -> bool:
    """The truth after the oldest one kept, at ``t_next``, is at least ``lag_s`` old at
    ``t_now``: the oldest one is dropped."""
    return t_next <= t_now - lag_s + LAG_SLACK_S


class EstimateConstants(NamedTuple):
    """What :func:`estimate_of` takes of an :class:`EstimateModel` (arrays of 12: position,
    velocity, attitude, body rates)."""

    sigma: np.ndarray
    walk: np.ndarray
    offset: np.ndarray
    walks: bool  # any walk
    tau: float
    second_order: bool


class BiasState(NamedTuple):
    """The walked bias, the first stage of a second-order walk, the time of the last walk."""

    walked: np.ndarray
    stage: np.ndarray
    walked_once: bool
    t_bias: float


def _walk(m: EstimateConstants, b: BiasState, dt: float, n12: np.ndarray) -> tuple[
        np.ndarray, np.ndarray]:
    """The bias (walked, stage) after ``dt`` on the normals ``n12``: a random walk, or a
    Gauss-Markov process of time constant tau (stepped exactly), or two such stages."""
    if m.tau > 0.0 and m.second_order:
        a = math.exp(-dt / m.tau)
        walked = a * b.walked + (1.0 - a) * b.stage
        return walked, a * b.stage + m.walk * math.sqrt(m.tau * (1.0 - a * a)) * n12
    if m.tau > 0.0:
        a = math.exp(-dt / m.tau)
        return a * b.walked + m.walk * math.sqrt(m.tau / 2.0 * (1.0 - a * a)) * n12, b.stage
    return b.walked + m.walk * math.sqrt(dt) * n12, b.stage


def _with_noise(rates: Vec3 | None, rn: Vec3) -> Vec3 | None:
    """The Euler rates of the estimate: the lagged true ones plus the body-rate noise (a
    function of its own so that numba drops the branch not taken)."""
    if rates is None:
        return None
    return (rates[0] + rn[0], rates[1] + rn[1], rates[2] + rn[2])


def estimate_of(m: EstimateConstants, b: BiasState, s: VehicleState, t: float, z: Any,
                i: int, replay: np.ndarray, replayed: bool) -> tuple[VehicleState, BiasState,
                                                                     int]:
    """The noisy estimate at t of the lagged truth ``s``, the bias after it and the next of
    the normals ``z`` (12 per walk, then 12 of noise: ``z[i:i + 12]``); ``replay``, when
    ``replayed``, is added to the bias."""
    if m.walks:
        if b.walked_once and t > b.t_bias:
            walked, stage = _walk(m, b, t - b.t_bias, z[i:i + 12])
            i += 12
            b = BiasState(walked, stage, True, t)
        else:
            b = BiasState(b.walked, b.stage, True, t)
    n = m.sigma * z[i:i + 12]
    i += 12
    bb = b.walked + m.offset
    if replayed:
        bb = bb + replay
    p, v, e, w = s.pos_enu_m, s.vel_enu_m_s, s.euler_rad, s.rates_flu_rad_s
    n0, n1, n2, n3, n4, n5 = float(n[0]), float(n[1]), float(n[2]), float(n[3]), float(
        n[4]), float(n[5])
    n6, n7, n8 = float(n[6]), float(n[7]), float(n[8])
    b0, b1, b2, b3, b4, b5 = float(bb[0]), float(bb[1]), float(bb[2]), float(bb[3]), float(
        bb[4]), float(bb[5])
    b6, b7, b8 = float(bb[6]), float(bb[7]), float(bb[8])
    rn = (float(n[9]) + float(bb[9]), float(n[10]) + float(bb[10]), float(n[11]) + float(bb[11]))
    return VehicleState(
        t, (p[0] + n0 + b0, p[1] + n1 + b1, p[2] + n2 + b2),
        (v[0] + n3 + b3, v[1] + n4 + b4, v[2] + n5 + b5),
        (e[0] + n6 + b6, e[1] + n7 + b7, wrap_pi(e[2] + n8 + b8)),
        (w[0] + rn[0], w[1] + rn[1], w[2] + rn[2]),
        _with_noise(s.euler_rates_rad_s, rn)), b, i


class _Normals:
    """``rng.standard_normal(12)`` as :func:`estimate_of` reads its draws: ``z[i:i + 12]``, each
    block once, in order."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.drawn = 0

    def __getitem__(self, k: slice) -> np.ndarray:
        if k.start != self.drawn or k.stop - k.start != 12:
            raise IndexError(f"normals {k} read out of order (next is {self.drawn})")
        self.drawn = k.stop
        return self.rng.standard_normal(12)


class EstimateModel:
    """Feed the truth with :meth:`push` every plant step; read :meth:`estimate`."""

    def __init__(self, cfg: EstimateConditions, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.rng = rng
        self.sigma = np.array((*cfg.pos_sigma_m, *cfg.vel_sigma_m_s, *cfg.att_sigma_rad,
                               *cfg.rate_sigma_rad_s))
        self.walk = np.array((*cfg.pos_bias_walk_m_sqrt_s, *cfg.vel_bias_walk_m_s_sqrt_s,
                              *cfg.att_bias_walk_rad_sqrt_s, *cfg.rate_bias_walk_rad_s_sqrt_s))
        self.offset = np.array((*cfg.pos_offset_m, *cfg.vel_offset_m_s, *cfg.att_offset_rad,
                                0.0, 0.0, 0.0))
        replay = cfg.replay
        self.replay = load_series(replay.series) if replay.series else None
        self.noisy = bool(self.sigma.any() or self.walk.any() or self.offset.any()
                          or self.replay)
        self.lag_s = cfg.lag_s
        self.tau = cfg.bias_time_constant_s
        self.second_order = cfg.bias_order == 2 and self.tau > 0.0
        self._k = self.constants
        self._no_replay = np.zeros(12)
        self.reset()

    def reset(self) -> None:
        self._hist: deque[VehicleState] = deque()
        self._latest: VehicleState | None = None
        self._walked = np.zeros(12)  # position, velocity, attitude, body rates
        self._stage = np.zeros(12)  # the first stage of a second-order walk
        if self.tau > 0.0:
            self._walked = self.walk * math.sqrt(self.tau / 2.0) * self.rng.standard_normal(12)
            if self.second_order:  # stationary: var x1 = 2 s^2, var x2 = s^2, cov = s^2
                self._stage = math.sqrt(2.0) * self._walked
                self._walked = 0.5 * self._stage + 0.5 * self.walk * math.sqrt(
                    self.tau / 2.0) * self.rng.standard_normal(12) * math.sqrt(2.0)
        self._t_bias: float | None = None
        self._clock = ReplayClock(self.cfg.replay.align)

    def push(self, truth: VehicleState) -> None:
        """The true state at ``truth.t_s`` (with the true Euler rates, for "measured")."""
        if self.lag_s == 0.0:
            self._latest = truth
            return
        hist = self._hist
        hist.append(truth)
        while len(hist) > 1 and lag_passed(hist[1].t_s, truth.t_s, self.lag_s):
            hist.popleft()

    def true_lagged(self) -> VehicleState:
        """The newest true state at least ``lag_s`` old (the oldest one pushed, at first)."""
        if self._latest is not None:
            return self._latest
        if not self._hist:
            raise RuntimeError("EstimateModel.push was never called")
        return self._hist[0]

    @property
    def constants(self) -> EstimateConstants:
        return EstimateConstants(self.sigma, self.walk, self.offset, bool(self.walk.any()),
                                 self.tau, self.second_order)

    @property
    def bias(self) -> BiasState:
        """The bias state :func:`estimate_of` takes."""
        tb = self._t_bias
        return BiasState(self._walked, self._stage, tb is not None, 0.0 if tb is None else tb)

    def estimate(self, t: float) -> VehicleState:
        """The estimate at ``t``: the lagged truth plus bias and noise, stamped ``t``."""
        s = self.true_lagged()
        if not self.noisy:
            return s if s.t_s == t else s._replace(t_s=t)
        replay = self._no_replay
        if self.replay is not None:
            replay = np.array(self.replay.at(self._clock.since(t, s.pos_enu_m[2])))
        est, b, _ = estimate_of(self._k, self.bias, s, t, _Normals(self.rng), 0, replay,
                                self.replay is not None)
        self._walked, self._stage = b.walked, b.stage
        self._t_bias = b.t_bias if b.walked_once else None
        return est
