"""External disturbances of the scenarios, added to the right-hand sides of (14)-(25).

``d3(t) = s(t) - s(t - 1)`` is a :class:`PulseDisturbance` on channel 19 (w'), matched in the
altitude loop; ``d4(t) = 2.5 sin 3t`` a :class:`SineDisturbance` on 20-24 (P', Q', R' matched,
phi', theta' mismatched).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import NamedTuple

from smc_offboard.core.params import Disturbance, PulseDisturbance
from smc_offboard.model.dynamics import FIRST_CHANNEL_EQ

DisturbanceFn = Callable[[float], tuple[float, ...] | None]


class DisturbanceConstants(NamedTuple):
    """The scenario's disturbances as numbers, per disturbance (pulse or sine, amplitude, pulse
    start and stop, sine omega and phase), and the (disturbance, state index) pairs they enter
    in order, the first ``n_pairs`` of them: tuples (padded for the compiled loop)."""

    pulse: tuple[bool, ...]
    amplitude: tuple[float, ...]
    start: tuple[float, ...]
    stop: tuple[float, ...]
    omega: tuple[float, ...]
    phase: tuple[float, ...]
    pair_term: tuple[int, ...]
    pair_channel: tuple[int, ...]
    n_pairs: int


def disturbance_constants(ds: Sequence[Disturbance], terms: int = 0,
                          pairs_at_least: int = 0) -> DisturbanceConstants:
    """The numbers of ``ds``: pulse = amplitude on [start, stop), sine = amplitude
    sin(omega t + phase); the tuples padded (zeros, never read) to at least ``terms``
    disturbances and ``pairs_at_least`` pairs, so that numba compiles one type for scenarios
    of different disturbances."""
    pairs = [(m, c - FIRST_CHANNEL_EQ) for m, d in enumerate(ds) for c in d.channels]
    more = max(terms - len(ds), 0)
    pad = (0,) * max(pairs_at_least - len(pairs), 0)

    def col(name: str) -> tuple[float, ...]:
        return tuple(float(getattr(d, name, 0.0)) for d in ds) + (0.0,) * more
    return DisturbanceConstants(
        tuple(isinstance(d, PulseDisturbance) for d in ds) + (False,) * more,
        col("amplitude"), col("start_s"), col("stop_s"), col("omega_rad_s"), col("phase_rad"),
        tuple(m for m, _ in pairs) + pad, tuple(i for _, i in pairs) + pad, len(pairs))


def disturbance_at(k: DisturbanceConstants, t: float) -> tuple[
        float, float, float, float, float, float, float, float, float, float, float, float]:
    """The 12 additive terms of the disturbances ``k`` at t, each added in order."""
    out = [0.0] * 12
    for j in range(k.n_pairs):
        m = k.pair_term[j]
        if k.pulse[m]:
            val = k.amplitude[m] if k.start[m] <= t < k.stop[m] else 0.0
        else:
            val = k.amplitude[m] * math.sin(k.omega[m] * t + k.phase[m])
        out[k.pair_channel[j]] += val
    return (out[0], out[1], out[2], out[3], out[4], out[5], out[6], out[7], out[8], out[9],
            out[10], out[11])


def make_disturbance(ds: Sequence[Disturbance]) -> DisturbanceFn:
    """t -> 12 additive terms for :func:`~smc_offboard.model.dynamics.derivatives` (None = 0):
    :func:`disturbance_at`."""
    if not ds:
        return lambda t: None
    k = disturbance_constants(ds)
    return lambda t: disturbance_at(k, t)


def disturbed_states(ds: Sequence[Disturbance]) -> tuple[int, ...]:
    """The state indices (channel - 14) that ``ds`` enter, in increasing order."""
    return tuple(sorted({c - FIRST_CHANNEL_EQ for d in ds for c in d.channels}))
