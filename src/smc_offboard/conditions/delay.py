"""A one-way message link: latency = fixed + U(0, jitter), loss with a probability; the
receiver keeps only messages newer (by send time) than the last it took, as a MAVLink receiver
that drops out-of-order telemetry. No I/O; simulated time only."""

from __future__ import annotations

from collections.abc import MutableSequence, Sequence
from typing import Any, Generic, TypeVar

import numpy as np

from smc_offboard.conditions.schema import LinkConditions

T = TypeVar("T")


#: a message counts as arrived this close after its arrival time (float times of a grid)
ARRIVAL_SLACK_S = 1e-12


def link_send(t: float, latency: float, jitter: float, loss: float, u: Any, i: int) -> tuple[
        bool, float, int]:
    """(lost, arrival time, next draw) of a message sent at t on a link that is not instant:
    lost with probability ``loss`` (one uniform ``u[i]`` when loss > 0), else delayed by
    ``latency + jitter U(0, 1)`` (one more uniform when jitter > 0)."""
    if loss > 0.0:
        i += 1
        if u[i - 1] < loss:
            return True, 0.0, i
    delay = latency
    if jitter > 0.0:
        delay += jitter * u[i]
        i += 1
    return False, t + delay, i


def link_best(arrival: Sequence[float], sent: Sequence[float], count: int, last_sent: float,
              t: float) -> int:
    """The index of the newest message (by send time) arrived by t and newer than
    ``last_sent``, of the first ``count`` pending; -1 when there is none."""
    best = -1
    for i in range(count):
        if arrival[i] <= t + ARRIVAL_SLACK_S and sent[i] > last_sent and (
                best < 0 or sent[i] > sent[best]):
            best = i
    return best


def link_keep(arrival: MutableSequence[float], sent: MutableSequence[float],
              slot: MutableSequence[Any], count: int, t: float) -> int:
    """Drop what has arrived by t from the first ``count`` pending (in place, the rest in their
    order): the count kept."""
    j = 0
    for i in range(count):
        if not arrival[i] <= t + ARRIVAL_SLACK_S:
            arrival[j], sent[j], slot[j] = arrival[i], sent[i], slot[i]
            j += 1
    return j


class _Uniforms:
    """``rng.random()`` as :func:`link_send` reads its draws: ``u[i]``, each i once, in order."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.drawn = 0

    def __getitem__(self, i: int) -> float:
        if i != self.drawn:
            raise IndexError(f"draw {i} read out of order (next is {self.drawn})")
        self.drawn += 1
        return float(self.rng.random())


class DelayLine(Generic[T]):
    """:meth:`send` at t, :meth:`receive` at t: the newest message that has arrived, or None."""

    def __init__(self, latency_s: float, jitter_s: float, loss: float,
                 rng: np.random.Generator) -> None:
        self.latency_s, self.jitter_s, self.loss = latency_s, jitter_s, loss
        self.rng = rng
        self.instant = latency_s == 0.0 and jitter_s == 0.0 and loss == 0.0
        self.sent = self.lost = 0
        self.reset()

    @classmethod
    def telemetry(cls, c: LinkConditions, rng: np.random.Generator) -> DelayLine[T]:
        return cls(c.telemetry_latency_s, c.telemetry_jitter_s, c.loss_fraction, rng)

    @classmethod
    def setpoints(cls, c: LinkConditions, rng: np.random.Generator) -> DelayLine[T]:
        return cls(c.setpoint_latency_s, c.setpoint_jitter_s, c.loss_fraction, rng)

    def reset(self) -> None:
        # the pending messages: arrival and send times, the message
        self._arrival: list[float] = []
        self._sent: list[float] = []
        self._msgs: list[T] = []
        self._ready: T | None = None  # an instant link's message
        self._last_sent = -float("inf")

    def send(self, t: float, msg: T) -> None:
        self.sent += 1
        if self.instant:
            self._ready = msg
            return
        u = _Uniforms(self.rng)
        lost, arrival, _ = link_send(t, self.latency_s, self.jitter_s, self.loss, u, 0)
        if lost:
            self.lost += 1
            return
        self._arrival.append(arrival)
        self._sent.append(t)
        self._msgs.append(msg)

    def receive(self, t: float) -> T | None:
        """The newest message arrived by ``t`` and not older than the last one taken."""
        if self.instant:
            msg, self._ready = self._ready, None
            return msg
        count = len(self._arrival)
        if not count:
            return None
        best = link_best(self._arrival, self._sent, count, self._last_sent, t)
        msg = self._msgs[best] if best >= 0 else None
        if best >= 0:
            self._last_sent = self._sent[best]
        kept = link_keep(self._arrival, self._sent, self._msgs, count, t)
        del self._arrival[kept:], self._sent[kept:], self._msgs[kept:]
        return msg


def periods_between(has_last: bool, last_t: float, t: float, period: float) -> int:
    """Control periods from the last sample a consumer took (at ``last_t``) to one sent at
    ``t``: at least 1, and 1 at the first."""
    return 1 if not has_last else max(1, round((t - last_t) / period))
