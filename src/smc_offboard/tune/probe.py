"""The batch engine run with what the tuner's constraints need and its :class:`Outcome` lacks:
per flight, how often the mixer had to change the law's command and the thrust command's total
variation.

:class:`smc_offboard.batch.setup.Outcome` carries RMSE, max |error|, bounded and steps only (a
campaign needs no more), and ``smc_offboard.batch`` has no hook on the commands. So this module
subclasses the engine's flight (``batch.group._Flight``) and reads every command where the
engine itself checks it (``_check(cmd, sel, k)``, called once per command computed, with or
without links): the plant, the laws and the outcomes are the engine's, unchanged. Coupled to
that private method: if the engine renames it, :func:`run_probed` fails loudly in the tests.

Saturated: the command's A^-1 u leaves [0, Omega_max^2] (the mixer has to change it; the
scalar simulator's ``saturated`` column, counted per command instead of per plant step).
Thrust total variation: sum |T_k - T_k-1| over the law's commands, divided by the flight's
duration (the ``chattering.thrust`` of ``metrics.json``, N/s).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from smc_offboard.batch import SimSetup, batchable
from smc_offboard.batch import group as batch_group
from smc_offboard.batch.arrays import Arr, VehicleArrays, inverse
from smc_offboard.batch.engine import CHUNK, group_key
from smc_offboard.batch.setup import Outcome
from smc_offboard.core.params import ParamError, plant_params


@dataclass
class Probed:
    """One flight: the engine's outcome, the saturated share of its commands and its thrust
    command's total variation per second (N/s)."""

    outcome: Outcome
    saturated_fraction: float
    thrust_tv_n_s: float


class _CommandStats:
    """Per sample of a group (its original place): commands, saturated ones, |dT| summed."""

    def __init__(self, setups: Sequence[SimSetup]) -> None:
        n = len(setups)
        self.model = VehicleArrays([plant_params(s.vehicle, s.scenario) for s in setups])
        self.count, self.saturated = np.zeros(n), np.zeros(n)
        self.tv, self.last = np.zeros(n), np.full(n, np.nan)

    def add(self, cmd: tuple[Arr, Arr, Arr, Arr], where: Arr) -> None:
        model = self.model.subset(where)
        sq = inverse(tuple(np.broadcast_to(c, where.shape) for c in cmd), model)
        lo = np.minimum(np.minimum(sq[0], sq[1]), np.minimum(sq[2], sq[3]))
        hi = np.maximum(np.maximum(sq[0], sq[1]), np.maximum(sq[2], sq[3]))
        self.saturated[where] += (lo < 0.0) | (hi > model.top)
        self.count[where] += 1.0
        thrust = np.broadcast_to(cmd[0], where.shape)
        step = np.abs(thrust - self.last[where])
        self.tv[where] += np.where(np.isfinite(step), step, 0.0)
        self.last[where] = thrust


class _ProbedFlight(batch_group._Flight):
    """The engine's flight, with every command also counted in ``stats``."""

    stats: _CommandStats

    def _check(self, cmd: tuple[Arr, Arr, Arr, Arr], sel: Arr | None, k: int) -> None:
        super()._check(cmd, sel, k)
        self.stats.add(cmd, self.orig if sel is None else self.orig[sel])


def _run_group(setups: Sequence[SimSetup]) -> list[Probed]:
    g = batch_group.Group(setups)
    flight = _ProbedFlight(g, None)
    flight.stats = stats = _CommandStats(setups)
    with np.errstate(all="ignore"):
        outcomes = flight.run()
    out = []
    for j, (s, o) in enumerate(zip(setups, outcomes, strict=True)):
        n = max(stats.count[j], 1.0)
        out.append(Probed(o, float(stats.saturated[j] / n),
                          float(stats.tv[j] / max(s.scenario.duration_s, 1e-9))))
    return out


def run_probed(setups: Sequence[SimSetup]) -> list[Probed]:
    """:func:`smc_offboard.batch.run_batch` of ``setups`` (every one batchable) with the
    command statistics; the same outcomes, in order."""
    out: list[Probed | None] = [None] * len(setups)
    groups: dict[tuple[Any, ...], list[int]] = {}
    for i, s in enumerate(setups):
        if not batchable(s):
            raise ParamError(f"smc-sim tune: flight {i} ({s.controller}, {s.actuator}) is not "
                             "batchable")
        groups.setdefault(group_key(s), []).append(i)
    for idx in groups.values():
        for lo in range(0, len(idx), CHUNK):
            part = idx[lo:lo + CHUNK]
            for i, r in zip(part, _run_group([setups[i] for i in part]), strict=True):
                out[i] = r
    return [r for r in out if r is not None]
