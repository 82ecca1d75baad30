"""The state estimate of :class:`smc_offboard.conditions.EstimateModel` for the samples of a
control class on arrays: the lagged truth plus noise, bias walk and offset, with each sample's
own random stream (``stream(seed, "estimate")``) drawn exactly as the scalar model draws it.

The scalar model draws nothing but ``standard_normal(12)`` from its stream (the stationary
start at its reset, then per estimate the walk's step, if it walks, and the noise), and a
Generator's ``standard_normal((B, 12))`` gives the same numbers as B successive
``standard_normal(12)`` calls; so each sample's normals are drawn in blocks of B and taken one
row per draw. The start itself is the scalar model's (built on the sample's stream, then the
blocks continue that stream). ``exp`` is libm's (``math.exp`` on the distinct values: numpy's
rounds differently); the rest are the scalar model's numpy operations in its order.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence

import numpy as np

from smc_offboard.batch import arrays
from smc_offboard.batch.arrays import Arr
from smc_offboard.batch.seen import Seen
from smc_offboard.batch.setup import SimSetup
from smc_offboard.conditions import EstimateModel, stream
from smc_offboard.conditions.schema import EstimateConditions
from smc_offboard.core.params_check import ParamError

#: Normals drawn per sample at a time (rows of 12).
BLOCK = 64


def libm_exp(v: Arr) -> Arr:
    """``math.exp`` of each value (computed once per distinct value)."""
    first = v.flat[0] if v.size else 0.0
    if v.size and bool((v == first).all()):  # one value (the usual row): no sort
        return np.full(v.shape, math.exp(float(first)))
    u, inv = np.unique(v, return_inverse=True)
    return np.array([math.exp(a) for a in u.tolist()])[inv.reshape(v.shape)]


def lag_steps(lag_s: float, h: float, n: int) -> Arr:
    """Per row k (0..n) how many rows back EstimateModel's lagged truth is: its history keeps
    the newest pushed state at least ``lag_s`` old (1e-12 s slack), or the oldest one."""
    t = np.arange(n + 1) * h
    front = np.searchsorted(t, t - lag_s + 1e-12, side="right") - 1
    front = np.maximum.accumulate(np.clip(front, 0, np.arange(n + 1)))
    return np.arange(n + 1) - front


class EstimateArrays:
    """The estimate models of a control class's samples (positions 0..N-1 of the class):
    :meth:`push` the truth every row when any lags, :meth:`estimate` on control steps."""

    def __init__(self, setups: Sequence[SimSetup], h: float, n: int) -> None:
        self.cfgs = [s.conditions.estimate for s in setups]
        self.seeds = [s.conditions.seed if s.seed is None else s.seed for s in setups]
        self.n_samples = len(setups)
        lags = [c.lag_s for c in self.cfgs]
        self.lagged = any(lag > 0.0 for lag in lags)
        if self.lagged:
            table = {lag: lag_steps(lag, h, n) for lag in set(lags)}
            keys = sorted(table)
            self.lag_id = np.array([keys.index(lag) for lag in lags])
            self.back = np.array([table[k] for k in keys])  # (lags, rows)
            self.ring_size = int(self.back.max()) + 1
        self.reset()

    @staticmethod
    def of(setups: Sequence[SimSetup], h: float, n: int) -> EstimateArrays | None:
        """The class's estimate, or None when every sample sees the truth; a ParamError for
        a replayed error (``estimate.replay``: the scalar engine's alone)."""
        replayed = next((s.conditions.name for s in setups
                         if s.conditions.estimate.replay.series), None)
        if replayed is not None:
            raise ParamError(f"conditions {replayed}: estimate.replay (a recorded flight's "
                             f"error) is not supported by the batch engine; use --engine "
                             f"scalar")
        if all(s.conditions.estimate == EstimateConditions() for s in setups):
            return None
        return EstimateArrays(setups, h, n)

    def reset(self) -> None:
        """Each sample's model built afresh on its stream (its stationary start drawn)."""
        models = [EstimateModel(c, stream(seed, "estimate"))
                  for c, seed in zip(self.cfgs, self.seeds, strict=True)]
        self.rngs = [m.rng for m in models]

        def col(name: str) -> Arr:
            return np.array([getattr(m, name) for m in models], dtype=float).T

        self.sigma, self.walk, self.offset = col("sigma"), col("walk"), col("offset")
        self.walked, self.stage = col("_walked"), col("_stage")  # the scalar model's start
        self.noisy = np.array([m.noisy for m in models])
        self.walks = np.array([bool(m.walk.any()) for m in models])
        self.tau = np.array([m.tau for m in models], dtype=float)
        self.mode = np.array([0 if m.tau == 0.0 else 2 if m.second_order else 1
                              for m in models])
        self.t_bias = np.full(self.n_samples, np.nan)
        self.buf = np.empty((self.n_samples, BLOCK, 12))
        self.cur = np.full(self.n_samples, BLOCK)
        self.ring: Arr | None = None
        self._every = np.arange(self.n_samples)  # the positions, to index by a slice or mask

    def take(self, pos: Arr) -> EstimateArrays:
        """These models for the samples at ``pos`` only, their state and streams kept."""
        out = copy.copy(self)
        out.n_samples = len(pos)
        out._every = np.arange(len(pos))
        out.rngs = [self.rngs[i] for i in pos]
        for name in ("noisy", "walks", "tau", "mode", "t_bias", "cur", "lag_id"):
            if hasattr(self, name):
                setattr(out, name, getattr(self, name)[pos])
        out.buf = self.buf[pos]
        for name in ("sigma", "walk", "offset", "walked", "stage"):
            setattr(out, name, getattr(self, name)[:, pos])
        if self.ring is not None:
            out.ring = self.ring[:, :, pos]
        return out

    def _normals(self, j: Arr | slice) -> Arr:
        """The next standard_normal(12) of each sample at ``j`` (a slice: all): (12, n)."""
        cur, buf = self.cur, self.buf
        at = self._every[j]
        for i in at[cur[j] >= BLOCK].tolist():
            buf[i] = self.rngs[i].standard_normal((BLOCK, 12))
            cur[i] = 0
        out = buf.reshape(-1, 12)[at * BLOCK + cur[j]]  # buf[j, cur[j]], one index
        cur[j] += 1
        return out.T

    def push(self, k: int, truth: Arr, idx: Arr | None) -> None:
        """The class's true state at row k (every row, when any sample lags): the columns
        ``idx`` (None: all) of the group's truth stack."""
        if self.ring is None:
            self.ring = np.empty((self.ring_size, len(truth), self.n_samples))
        slot = self.ring[k % self.ring_size]
        if idx is None:
            slot[...] = truth
        else:
            np.take(truth, idx, axis=1, out=slot)

    def _lagged(self, k: int, pos: Arr | None, now: Seen | None) -> Arr:
        """The lagged truth of the samples at ``pos`` (None: all) as a stack."""
        if not self.lagged:
            assert now is not None
            s = now.stack()
            return s.copy() if s is now.stacked else s  # written in place by the caller
        ring = self.ring
        assert ring is not None
        if len(self.back) == 1:  # one lag: one slot of the ring, (12, n) contiguous
            slot = ring[(k - int(self.back[0, k])) % self.ring_size]
            return slot.copy() if pos is None else slot[:, pos]
        j = np.arange(self.n_samples) if pos is None else pos
        back = self.back[self.lag_id[j], k]
        return ring[(k - back) % self.ring_size, :, j].T

    def estimate(self, k: int, t: float, pos: Arr | None, now: Seen | None) -> Seen:
        """EstimateModel.estimate(t) of the samples at ``pos`` (None: all): ``now`` their truth
        at row k (None when the truth was pushed)."""
        s = self._lagged(k, pos, now)
        j: Arr | slice = slice(None) if pos is None else np.asarray(pos)
        is_noisy = self.noisy[j]
        if not is_noisy.any():
            return Seen.of_stack(s)
        walks = self.walks[j]
        self._walk(t, j if walks.all() else self._every[j][walks])
        every = bool(is_noisy.all())
        noisy = j if every else self._every[j][is_noisy]
        n = self.sigma[:, noisy] * self._normals(noisy)
        b = self.walked[:, noisy] + self.offset[:, noisy]
        est = s if every else s[:, is_noisy]  # s is a new array: written in place
        for i in range(9):  # position, velocity, attitude: + noise + bias
            est[i] = est[i] + n[i] + b[i]
        est[8] = arrays.wrap_pi(est[8])
        rn = n[9:12] + b[9:12]
        est[9:12] = est[9:12] + rn
        if len(est) == 15:
            est[12:15] = est[12:15] + rn
        if est is not s:
            s[:, is_noisy] = est
        return Seen.of_stack(s)

    def _walk(self, t: float, w: Arr | slice) -> None:
        """The bias walk of the samples at ``w`` (those that walk; a slice: all) to time t."""
        tb = self.t_bias[w].copy()  # a view where w is a slice: written below
        stepped = ~np.isnan(tb) & (t > tb)
        self.t_bias[w] = t
        every = bool(stepped.all())
        go: Arr | slice = w
        if not every:
            go = self._every[w][stepped]
            if not len(go):
                return
        dt = t - tb if every else t - tb[stepped]
        n12 = self._normals(go)
        walk, tau, mode = self.walk[:, go], self.tau[go], self.mode[go]
        a = libm_exp(-dt / np.where(tau > 0.0, tau, 1.0))
        walked, stage = self.walked[:, go], self.stage[:, go]  # views where go is a slice
        second, first = mode == 2, mode == 1
        if second.all():  # np.where(second, ...) below, without the branches not taken
            new = a * walked + (1.0 - a) * stage
            self.stage[:, go] = a * stage + walk * np.sqrt(tau * (1.0 - a * a)) * n12
            self.walked[:, go] = new
            return
        # mode 1 (Gauss-Markov) and the rest (random walk), each computed only where taken
        markov = (a * walked + walk * np.sqrt(tau / 2.0 * (1.0 - a * a)) * n12
                  if first.any() else None)
        plain = None if first.all() else walked + walk * np.sqrt(dt) * n12
        if markov is None or plain is None:
            new = plain if markov is None else markov
        else:
            new = np.where(first, markov, plain)
        if second.any():
            new = np.where(second, a * walked + (1.0 - a) * stage, new)
            stage = np.where(second, a * stage + walk * np.sqrt(tau * (1.0 - a * a)) * n12,
                             stage)
            self.stage[:, go] = stage
        self.walked[:, go] = new
