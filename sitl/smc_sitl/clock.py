"""Time: the simulated clock (integer microseconds since boot) and real-time pacing.

:class:`Pacer` paces steps against absolute deadlines ``t0 + k * period / speed`` (never relative
sleeps, so errors do not accumulate): it waits for I/O until shortly before each deadline, then
polls it (spinning) for the last ``spin_s``, and records how late each step started
(``errors_s``). Waking from a sleep can take a millisecond on a virtual machine: a ``spin_s`` of
one period never sleeps, at the price of a busy core. If it falls more than ``max_lag_s`` behind
(a stopped process, an overloaded machine) it re-anchors instead of bursting to catch up.
Lockstep needs no pacer: the MAVLink service advances :class:`SimClock` per setpoint.
"""

from __future__ import annotations

import os
import time
from collections import deque
from collections.abc import Callable


class SimClock:
    """Simulated time since boot, advanced by whole plant steps (no float drift)."""

    def __init__(self, dt_us: int) -> None:
        self.dt_us = dt_us
        self.t_us = 0
        self.steps = 0

    @property
    def t_s(self) -> float:
        return self.t_us * 1e-6

    def advance(self) -> None:
        self.t_us += self.dt_us
        self.steps += 1


class Pacer:
    """Absolute-deadline pacing of a fixed-period loop at ``speed`` x real time."""

    def __init__(self, period_s: float, speed: float = 1.0, spin_s: float = 2e-4,
                 max_lag_s: float = 0.1, history: int = 100_000,
                 now: Callable[[], float] = time.perf_counter) -> None:
        if not (period_s > 0.0 and speed > 0.0):
            raise ValueError("period and speed must be > 0")
        self.period = period_s / speed
        self.spin_s = spin_s
        self.max_lag_s = max_lag_s
        self.now = now
        self.errors_s: deque[float] = deque(maxlen=history)
        self.reanchors = 0
        self._t0 = now()
        self._k = 0

    def start(self) -> None:
        self._t0 = self.now()
        self._k = 0

    def wait(self, wait_io: Callable[[float], None], slack_s: float = 0.0) -> None:
        """Return at the next deadline; ``wait_io(timeout_s)`` serves I/O meanwhile.

        With ``slack_s`` (coarse pacing), a deadline still ahead is waited for until
        ``slack_s`` after it, so the steps due meanwhile then run at once, back to back: one
        wake-up per ``slack_s`` instead of one per period."""
        self._k += 1
        deadline = self._t0 + self._k * self.period
        now = self.now()
        wake = deadline + slack_s if now < deadline else deadline
        while now < wake:
            left = wake - now
            wait_io(left - self.spin_s if left > self.spin_s else 0.0)
            now = self.now()
        late = now - deadline
        self.errors_s.append(late)
        if late > self.max_lag_s:
            self.reanchors += 1
            self._t0, self._k = now, 0


def request_realtime_priority(priority: int) -> str | None:
    """Ask the OS for SCHED_FIFO at ``priority`` (Linux, needs CAP_SYS_NICE); None on success,
    else why not. On a loaded machine this is what keeps the period error small."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (AttributeError, OSError) as exc:
        return f"real-time priority not granted: {exc}"
    return None
