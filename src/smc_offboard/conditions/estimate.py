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

import numpy as np

from smc_offboard.conditions.replay import ReplayClock, load_series
from smc_offboard.conditions.schema import EstimateConditions
from smc_offboard.core.frames import wrap_pi
from smc_offboard.core.types import VehicleState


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
        cut = truth.t_s - self.lag_s
        while len(hist) > 1 and hist[1].t_s <= cut + 1e-12:
            hist.popleft()

    def true_lagged(self) -> VehicleState:
        """The newest true state at least ``lag_s`` old (the oldest one pushed, at first)."""
        if self._latest is not None:
            return self._latest
        if not self._hist:
            raise RuntimeError("EstimateModel.push was never called")
        return self._hist[0]

    def estimate(self, t: float) -> VehicleState:
        """The estimate at ``t``: the lagged truth plus bias and noise, stamped ``t``."""
        s = self.true_lagged()
        if not self.noisy:
            return s if s.t_s == t else s._replace(t_s=t)
        if self.walk.any():
            if self._t_bias is not None and t > self._t_bias:
                dt = t - self._t_bias
                n12 = self.rng.standard_normal(12)
                if self.tau > 0.0 and self.second_order:
                    a = math.exp(-dt / self.tau)
                    self._walked = a * self._walked + (1.0 - a) * self._stage
                    self._stage = a * self._stage + self.walk * math.sqrt(
                        self.tau * (1.0 - a * a)) * n12
                elif self.tau > 0.0:
                    a = math.exp(-dt / self.tau)
                    self._walked = a * self._walked + self.walk * math.sqrt(
                        self.tau / 2.0 * (1.0 - a * a)) * n12
                else:
                    self._walked += self.walk * math.sqrt(dt) * n12
            self._t_bias = t
        n = (self.sigma * self.rng.standard_normal(12)).tolist()
        b = (self._walked + self.offset).tolist()
        if self.replay is not None:
            r = self.replay.at(self._clock.since(t, s.pos_enu_m[2]))
            b = [u + v for u, v in zip(b, r, strict=True)]
        p, v, e, w = s.pos_enu_m, s.vel_enu_m_s, s.euler_rad, s.rates_flu_rad_s
        rn = (n[9] + b[9], n[10] + b[10], n[11] + b[11])
        rates = s.euler_rates_rad_s
        return VehicleState(
            t, (p[0] + n[0] + b[0], p[1] + n[1] + b[1], p[2] + n[2] + b[2]),
            (v[0] + n[3] + b[3], v[1] + n[4] + b[4], v[2] + n[5] + b[5]),
            (e[0] + n[6] + b[6], e[1] + n[7] + b[7], wrap_pi(e[2] + n[8] + b[8])),
            (w[0] + rn[0], w[1] + rn[1], w[2] + rn[2]),
            None if rates is None else (rates[0] + rn[0], rates[1] + rn[1], rates[2] + rn[2]))
