"""External disturbances of the scenarios, added to the right-hand sides of (14)-(25).

``d3(t) = s(t) - s(t - 1)`` is a :class:`PulseDisturbance` on channel 19 (w'), matched in the
altitude loop; ``d4(t) = 2.5 sin 3t`` a :class:`SineDisturbance` on 20-24 (P', Q', R' matched,
phi', theta' mismatched).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

from smc_offboard.core.params import Disturbance, PulseDisturbance
from smc_offboard.model.dynamics import FIRST_CHANNEL_EQ

DisturbanceFn = Callable[[float], tuple[float, ...] | None]


def make_disturbance(ds: Sequence[Disturbance]) -> DisturbanceFn:
    """t -> 12 additive terms for :func:`~smc_offboard.model.dynamics.derivatives` (None = 0)."""
    if not ds:
        return lambda t: None
    # per disturbance: pulse = amplitude on [start, stop), sine = amplitude sin(omega t + phase)
    terms = [(isinstance(d, PulseDisturbance), d.amplitude, getattr(d, "start_s", 0.0),
              getattr(d, "stop_s", 0.0), getattr(d, "omega_rad_s", 0.0),
              getattr(d, "phase_rad", 0.0), [c - FIRST_CHANNEL_EQ for c in d.channels])
             for d in ds]
    sin = math.sin

    def at(t: float) -> tuple[float, ...] | None:
        out = [0.0] * 12
        for pulse, amplitude, start, stop, omega, phase, channels in terms:
            if pulse:
                val = amplitude if start <= t < stop else 0.0
            else:
                val = amplitude * sin(omega * t + phase)
            for i in channels:
                out[i] += val
        return tuple(out)
    return at


def disturbed_states(ds: Sequence[Disturbance]) -> tuple[int, ...]:
    """The state indices (channel - 14) that ``ds`` enter, in increasing order."""
    return tuple(sorted({c - FIRST_CHANNEL_EQ for d in ds for c in d.channels}))
