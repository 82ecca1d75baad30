"""The message links of :class:`smc_offboard.conditions.DelayLine` for the samples of a control
class on arrays: latency + U(0, jitter), loss with a probability, delivery of the newest
message (by send time) that has arrived and is newer than the last one taken.

Each sample's link draws from its own ``stream(seed, source)`` exactly as the scalar line
does: nothing but ``random()``, one per message when it can be lost, one more per message kept
when it jitters. A Generator's ``random(B)`` gives the numbers of B successive ``random()``
calls, so each sample's uniforms are drawn in blocks of B and read one at a time. An instant
link is a line without delay, loss or draws (what the scalar one's ready message gives).
Messages in flight are kept by a row before their arrival, so that a receive looks only at
those that may have arrived.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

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
        self.buf = np.empty((BLOCK, N))  # draw-major: a row's reads are near
        self.cur = np.full(N, BLOCK)
        #: messages in flight by the row before which none arrives: (samples, arrival, sent,
        #: payload (size, n)) each
        self.pending: dict[int, list[tuple[Arr, Arr, Arr, Arr]]] = {}
        self.last_sent = np.full(N, -math.inf)
        self.sent = np.zeros(N, dtype=int)
        self.lost = np.zeros(N, dtype=int)

    def _uniforms(self, j: Arr) -> Arr:
        """The next random() of each sample at ``j``."""
        cur, buf = self.cur, self.buf
        for i in j[cur[j] >= BLOCK].tolist():
            buf[:, i] = self.rngs[i].random(BLOCK)
            cur[i] = 0
        out = buf.reshape(-1)[cur[j] * self.n_samples + j]  # buf[cur[j], j], one index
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
        row = np.floor((arrival - 1e-12) / self.h).astype(int) - 1  # never after its arrival
        order = np.argsort(row, kind="stable")  # by row, each row's messages in send order
        rows = row[order]
        cut = np.flatnonzero(rows[1:] != rows[:-1]) + 1
        j, arrival, msg = j[order], arrival[order], msg[:, order]
        for lo, hi in zip([0, *cut.tolist()], [*cut.tolist(), len(j)], strict=True):
            self.pending.setdefault(int(rows[lo]), []).append(
                (j[lo:hi], arrival[lo:hi], np.full(hi - lo, t), msg[:, lo:hi]))

    def receive(self, t: float) -> tuple[Arr, Arr]:
        """DelayLine.receive(t) of every sample: (whether it took a message (N,), the messages
        taken (size, N); garbage where none was)."""
        j, msg = self.receive_picked(t)
        took = np.zeros(self.n_samples, dtype=bool)
        out = np.empty((self.size, self.n_samples))
        took[j] = True
        out[:, j] = msg
        return took, out

    def receive_picked(self, t: float) -> tuple[Arr, Arr]:
        """DelayLine.receive(t) of every sample: (the samples that took a message, ascending;
        their messages (size, len)), as :meth:`receive` without the full arrays."""
        top = int(math.floor((t + 1e-12) / self.h)) + 1
        due = [r for r in self.pending if r <= top]
        if not due:
            return _NONE, np.empty((self.size, 0))
        parts = [p for r in due for p in self.pending.pop(r)]
        if len(parts) == 1:
            j, arrival, sent, msg = parts[0]
        else:
            j, arrival, sent = (np.concatenate([p[i] for p in parts]) for i in range(3))
            msg = np.concatenate([p[3] for p in parts], axis=1)
        arrived = arrival <= t + 1e-12
        if not arrived.all():  # looked at again on the next receive
            later = ~arrived
            self.pending.setdefault(top, []).append((j[later], arrival[later], sent[later],
                                                     msg[:, later]))
        pick = np.flatnonzero(arrived & (sent > self.last_sent[j]))  # the fresh messages
        pick = pick[np.lexsort((sent[pick], j[pick]))]  # the newest of each sample last
        mine = j[pick]
        newest = np.ones(len(pick), dtype=bool)
        newest[:-1] = mine[1:] != mine[:-1]
        pick = pick[newest]
        j = j[pick]
        self.last_sent[j] = sent[pick]
        return j, msg[:, pick]


_NONE = np.zeros(0, dtype=int)
