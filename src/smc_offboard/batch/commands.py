"""The batch engine's outcomes with two statistics of the laws' commands per flight, through the
public command hook of :meth:`smc_offboard.batch.group.Group.run` (the flights themselves are
:func:`smc_offboard.batch.run_batch`'s, unchanged).

Saturated share: of the commands the law computed, those whose A^-1 u leaves
[0, Omega_max^2] (the mixer has to change them; the scalar simulator's ``saturated`` column,
counted per command instead of per plant step). Thrust total variation: sum |T_k - T_k-1| over
the law's commands divided by the flight's duration (``metrics.json``'s ``chattering.thrust``,
N/s).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from smc_offboard.batch.arrays import Arr, VehicleArrays, inverse
from smc_offboard.batch.engine import CHUNK, batch_groups
from smc_offboard.batch.group import Group
from smc_offboard.batch.setup import Outcome, SimSetup
from smc_offboard.core.params import plant_params


@dataclass(frozen=True)
class CommandOutcome:
    """One flight: the engine's :class:`Outcome`, the saturated share of its law's commands and
    their thrust's total variation per second (N/s)."""

    outcome: Outcome
    saturated_fraction: float
    thrust_tv_n_s: float


class CommandStats:
    """A :data:`~smc_offboard.batch.group.CommandHook` that counts, per sample of a group, the
    commands, the saturated ones and the thrust's |dT| summed."""

    def __init__(self, setups: Sequence[SimSetup]) -> None:
        n = len(setups)
        self.model = VehicleArrays([plant_params(s.vehicle, s.scenario) for s in setups])
        self.count, self.saturated = np.zeros(n), np.zeros(n)
        self.tv, self.last = np.zeros(n), np.full(n, np.nan)

    def __call__(self, cmd: tuple[Arr, Arr, Arr, Arr], where: Arr, k: int) -> None:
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


def _run_group(setups: Sequence[SimSetup]) -> list[CommandOutcome]:
    stats = CommandStats(setups)
    outcomes = Group(setups).run(on_command=stats)
    out = []
    for j, (s, o) in enumerate(zip(setups, outcomes, strict=True)):
        n = max(stats.count[j], 1.0)
        out.append(CommandOutcome(o, float(stats.saturated[j] / n),
                                  float(stats.tv[j] / max(s.scenario.duration_s, 1e-9))))
    return out


def run_batch_commands(setups: Sequence[SimSetup]) -> list[CommandOutcome]:
    """:func:`smc_offboard.batch.run_batch` of ``setups`` with the command statistics: the same
    outcomes, in order. Every setup must be batchable (ValueError naming the first that is
    not: the scalar simulator has no such hook)."""
    out: list[CommandOutcome | None] = [None] * len(setups)
    for idx in batch_groups(setups):
        for lo in range(0, len(idx), CHUNK):
            part = idx[lo:lo + CHUNK]
            for i, r in zip(part, _run_group([setups[i] for i in part]), strict=True):
                out[i] = r
    return [r for r in out if r is not None]
