"""A control class's numbers that depend on the control period, per sample at each multiple
of its period (an offboard law stepped over the periods since its last message), each
sample's computed at its first need."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from smc_offboard.batch.arrays import Arr

#: ``compute(steps, samples)``: the numbers of those samples (positions in the class) at
#: ``steps`` periods, each of shape (..., len(samples)).
Compute = Callable[[int, list[int]], dict[str, Arr]]


class PeriodTable:
    """The numbers of N samples at each multiple of their periods, by name."""

    def __init__(self, n_samples: int, compute: Compute) -> None:
        self.n_samples, self.compute = n_samples, compute
        self.tables: dict[int, tuple[dict[str, Arr], Arr]] = {}

    def at(self, steps: int, pos: Arr) -> dict[str, Arr]:
        """The numbers of the samples at ``pos`` at ``steps`` periods (copies)."""
        hit = self.tables.get(steps)
        if hit is None:
            hit = self.tables[steps] = ({}, np.zeros(self.n_samples, dtype=bool))
        table, done = hit
        new = pos[~done[pos]]
        if len(new):
            for name, v in self.compute(steps, new.tolist()).items():
                if name not in table:
                    table[name] = np.zeros((*v.shape[:-1], self.n_samples))
                table[name][..., new] = v
            done[new] = True
        return {name: a[..., pos] for name, a in table.items()}

    def mixed(self, pos: Arr, steps: Arr) -> dict[str, Arr]:
        """The numbers of the samples at ``pos``, each at its ``steps`` periods."""
        got = self.at(1, pos)
        for m in np.unique(steps).tolist():
            if m != 1:
                sel = steps == m
                for name, a in self.at(m, pos[sel]).items():
                    got[name][..., sel] = a
        return got
