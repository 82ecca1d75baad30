"""The link's round trip measured with TIMESYNC: requests go out through the flight's port,
answers come in through :meth:`TimesyncProbe.on_message`.

A request carries ``tc1 = 0`` and ``ts1`` = our clock in ns; PX4 and ArduPilot answer at once
with their own time in ``tc1`` and our ``ts1`` back, so the round trip is the time since that
request. Answers to requests that are not the probe's (ArduCopter's lockstep tick, another
client's) carry a ``ts1`` it never sent and are ignored.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from smc_offboard.offboard.port import MavlinkPort

#: One request every this long while the probe runs (50 Hz: 100 samples in 2 s, 24 B each).
REQUEST_INTERVAL_S = 0.02


def quantile(values: list[float], q: float) -> float:
    """The ``q`` quantile of ``values`` (linear between order statistics)."""
    v = sorted(values)
    pos = q * (len(v) - 1)
    lo = int(pos)
    hi = min(lo + 1, len(v) - 1)
    return v[lo] + (v[hi] - v[lo]) * (pos - lo)


class TimesyncProbe:
    """TIMESYNC requests while :attr:`running`; ``round_trips_s`` the answers' round trips."""

    def __init__(self, port: MavlinkPort, clock: Callable[[], float]) -> None:
        self._port = port
        self._clock = clock
        self.running = False
        self.requests = 0
        self.round_trips_s: list[float] = []
        self._sent: dict[int, float] = {}  # ts1 -> when sent
        self._next = 0.0

    def start(self) -> None:
        self.running = True
        self._next = self._clock()

    def stop(self) -> None:
        self.running = False

    def poll(self, now: float) -> None:
        """A request when one is due."""
        if not self.running or now < self._next:
            return
        ts1 = int(now * 1e9)
        self._sent[ts1] = now
        self._port.send(self._port.packer.timesync_encode(0, ts1))
        self.requests += 1
        self._next = now + REQUEST_INTERVAL_S

    def on_message(self, msg: Any) -> None:
        """A TIMESYNC of the autopilot's: the round trip of the request it answers."""
        if msg.tc1 == 0:
            return  # a request (PX4 asks us too)
        sent = self._sent.pop(msg.ts1, None)
        if sent is not None:
            self.round_trips_s.append(self._clock() - sent)

    def p50_p99(self) -> tuple[float, float] | None:
        """The round trip's median and 99th percentile (s), None without an answer."""
        if not self.round_trips_s:
            return None
        return quantile(self.round_trips_s, 0.5), quantile(self.round_trips_s, 0.99)


__all__ = ["REQUEST_INTERVAL_S", "TimesyncProbe", "quantile"]
