"""External disturbances of the scenarios, added to the right-hand sides of (14)-(25).

``d3(t) = s(t) - s(t - 1)`` is a :class:`PulseDisturbance` on channel 19 (w'), matched in the
altitude loop; ``d4(t) = 2.5 sin 3t`` a :class:`SineDisturbance` on 20-24 (P', Q', R' matched,
phi', theta' mismatched).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

from smc_offboard.model.dynamics import FIRST_CHANNEL_EQ
from smc_offboard.params import Disturbance, PulseDisturbance

DisturbanceFn = Callable[[float], tuple[float, ...] | None]


def _value(d: Disturbance, t: float) -> float:
    if isinstance(d, PulseDisturbance):
        return d.amplitude if d.start_s <= t < d.stop_s else 0.0
    return d.amplitude * math.sin(d.omega_rad_s * t + d.phase_rad)


def make_disturbance(ds: Sequence[Disturbance]) -> DisturbanceFn:
    """t -> 12 additive terms for :func:`~smc_offboard.model.dynamics.derivatives` (None = 0)."""
    if not ds:
        return lambda t: None
    idx = [[c - FIRST_CHANNEL_EQ for c in d.channels] for d in ds]

    def at(t: float) -> tuple[float, ...] | None:
        out = [0.0] * 12
        for d, channels in zip(ds, idx, strict=True):
            val = _value(d, t)
            for i in channels:
                out[i] += val
        return tuple(out)
    return at
