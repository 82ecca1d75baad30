"""The cyclic garbage collector, kept out of the control steps' way during a flight.

The loop makes no reference cycles (measured: none in 5,000 steps of s1), so the collector only
costs it time, and at random: a young-generation pass took 0.1-1 ms about every 100 steps, one
over the ~10^5 objects of the imports and the setup 1-100 ms, i.e. the step's p99 latency. For
the flight the setup's objects are frozen out of its reach and the automatic collection is off;
:meth:`StepCollector.after_step` runs the passes the thresholds call for right after a control
step's setpoint has left (the next telemetry is a period away), so memory behaves as before.
"""

from __future__ import annotations

import gc
from types import TracebackType


class StepCollector:
    """``with StepCollector() as gcs: ... gcs.after_step()``; the collector as it was after."""

    def __init__(self) -> None:
        self._was_enabled = gc.isenabled()

    def __enter__(self) -> StepCollector:
        self._was_enabled = gc.isenabled()
        gc.disable()
        gc.freeze()  # no collection first: over the setup's objects it took 0.1-0.2 s
        return self

    def after_step(self) -> None:
        """The generation-0 or -1 pass that is due by the collector's own thresholds."""
        count0, count1, _ = gc.get_count()
        limit0, limit1, _ = gc.get_threshold()
        if limit0 <= 0:
            return  # collection switched off by the user (gc.set_threshold(0))
        if count1 >= limit1:
            gc.collect(1)
        elif count0 >= limit0:
            gc.collect(0)

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        gc.unfreeze()
        if self._was_enabled:
            gc.enable()


__all__ = ["StepCollector"]
