"""The message links of :class:`smc_offboard.conditions.DelayLine` for the samples of a control
class on arrays: latency + U(0, jitter), loss with a probability, delivery of the newest
message (by send time) that has arrived and is newer than the last one taken.

Each sample's link draws from its own ``stream(seed, source)`` exactly as the scalar line
does: nothing but ``random()``, one per message when it can be lost, one more per message kept
when it jitters. A Generator's ``random(B)`` gives the numbers of B successive ``random()``
calls, so each sample's uniforms are drawn in blocks of B and read one at a time. An instant
link is a line without delay, loss or draws (what the scalar one's ready message gives).
Messages in flight are kept by send, each send's by arrival, so that a receive takes a slice
of those that have arrived.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from smc_offboard.batch.arrays import Arr
from smc_offboard.batch.setup import SimSetup
from smc_offboard.conditions import stream

#: Uniforms drawn per sample at a time.
BLOCK = 256


def _line(s: SimSetup, source: str) -> tuple[float, float, float]:
    """(latency, jitter, loss) of ``s``'s ``source`` link (0, 0, 0 when instant)."""
    c = s.conditions.link
    lat, jit = ((c.telemetry_latency_s, c.telemetry_jitter_s) if source == "telemetry"
                else (c.setpoint_latency_s, c.setpoint_jitter_s))
    return lat, jit, c.loss_fraction


class LinkArrays:
    """One link direction (``source``: ``telemetry`` or ``setpoints``) of N samples carrying
    messages of ``size`` numbers: :meth:`send` from some samples at t, :meth:`receive` at t."""

    def __init__(self, setups: Sequence[SimSetup], source: str, size: int, h: float) -> None:
        lines = [_line(s, source) for s in setups]
        self.latency = np.array([a[0] for a in lines], dtype=float)
        self.jitter = np.array([a[1] for a in lines], dtype=float)
        self.loss = np.array([a[2] for a in lines], dtype=float)
        self.seeds = [s.conditions.seed if s.seed is None else s.seed for s in setups]
        self.source, self.size, self.n_samples, self.h = source, size, len(setups), h
        self.reset()

    @staticmethod
    def of(setups: Sequence[SimSetup], source: str, size: int, h: float) -> LinkArrays | None:
        """The class's link, or None when every sample's is instant."""
        if all(_line(s, source) == (0.0, 0.0, 0.0) for s in setups):
            return None
        return LinkArrays(setups, source, size, h)

    def reset(self) -> None:
        N = self.n_samples
        self.rngs = [stream(seed, self.source) for seed in self.seeds]
        self.buf = np.empty((N, BLOCK))
        self.cur = np.full(N, BLOCK)
        #: messages in flight, per send: [samples, arrivals (ascending), send time, payloads
        #: (size, n), how many have been taken]
        self.pending: list[list[Any]] = []
        self.last_sent = np.full(N, -math.inf)
        self.sent = np.zeros(N, dtype=int)
        self.lost = np.zeros(N, dtype=int)

    def _uniforms(self, j: Arr) -> Arr:
        """The next random() of each sample at ``j``."""
        cur, buf = self.cur, self.buf
        for i in j[cur[j] >= BLOCK].tolist():
            buf[i] = self.rngs[i].random(BLOCK)
            cur[i] = 0
        out = buf.reshape(-1)[j * BLOCK + cur[j]]  # buf[j, cur[j]], one index
        cur[j] += 1
        return out

    def send(self, j: Arr, t: float, msg: Arr) -> None:
        """DelayLine.send(t, msg) of the samples at ``j`` (``msg``: (size, len(j)))."""
        self.sent[j] += 1
        loss = self.loss[j]
        may_lose = loss > 0.0
        if may_lose.all():  # as below, without the selections
            keep = ~(self._uniforms(j) < loss)
            self.lost[j[~keep]] += 1
        elif may_lose.any():
            keep = np.ones(len(j), dtype=bool)
            lossy = j[may_lose]
            keep[may_lose] = ~(self._uniforms(lossy) < self.loss[lossy])
            self.lost[j[~keep]] += 1
        else:
            keep = None
        if keep is not None and not keep.all():
            j, msg = j[keep], msg[:, keep]
        if not len(j):
            return
        delay = self.latency[j]
        jitter = self.jitter[j]
        shaky = jitter > 0.0
        if shaky.all():
            delay = delay + jitter * self._uniforms(j)
        elif shaky.any():
            js = j[shaky]
            delay[shaky] = delay[shaky] + self.jitter[js] * self._uniforms(js)
        arrival = t + delay
        order = np.argsort(arrival, kind="stable")  # by arrival (ties in send order)
        self.pending.append([j[order], arrival[order], t, msg[:, order], 0])

    def receive_picked(self, t: float) -> tuple[Arr, Arr]:
        """DelayLine.receive(t) of every sample: (the samples that took a message, ascending;
        their messages (size, len))."""
        lim = t + 1e-12
        parts = []
        for p in self.pending:  # each send's messages that have arrived: a slice
            arrival, lo = p[1], p[4]
            if arrival[lo] <= lim:
                hi = p[4] = int(np.searchsorted(arrival, lim, side="right"))
                parts.append((p[0][lo:hi], p[2], p[3][:, lo:hi]))
        if not parts:
            return _NONE, np.empty((self.size, 0))
        self.pending = [p for p in self.pending if p[4] < len(p[1])]
        if len(parts) == 1:
            j, sent, msg = parts[0][0], np.full(len(parts[0][0]), parts[0][1]), parts[0][2]
        else:
            j = np.concatenate([p[0] for p in parts])
            sent = np.repeat([p[1] for p in parts], [len(p[0]) for p in parts])
            msg = np.concatenate([p[2] for p in parts], axis=1)
        pick = np.flatnonzero(sent > self.last_sent[j])  # the fresh messages
        pick = pick[np.lexsort((sent[pick], j[pick]))]  # the newest of each sample last
        mine = j[pick]
        newest = np.ones(len(pick), dtype=bool)
        newest[:-1] = mine[1:] != mine[:-1]
        pick = pick[newest]
        j = j[pick]
        self.last_sent[j] = sent[pick]
        return j, msg[:, pick]


_NONE = np.zeros(0, dtype=int)
