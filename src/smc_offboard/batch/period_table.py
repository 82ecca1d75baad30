"""A control class's numbers that depend on the control period, per sample at each multiple
of its period (an offboard law stepped over the periods since its last message), each
sample's computed at its first need."""

from __future__ import annotations

from collections.abc import Callable, Sequence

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

    def at(self, steps: int, pos: Arr, names: Sequence[str] | None = None) -> dict[str, Arr]:
        """The numbers (those of ``names``, None: all) of the samples at ``pos`` at ``steps``
        periods (copies)."""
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
        return {name: table[name][..., pos] for name in (table if names is None else names)}

    def mixed(self, pos: Arr, steps: Arr, names: Sequence[str] | None = None) -> dict[str, Arr]:
        """The numbers (of ``names``, None: all) of the samples at ``pos``, each at its
        ``steps`` periods."""
        got = self.at(1, pos, names)
        for m in np.unique(steps).tolist():
            if m != 1:
                sel = steps == m
                for name, a in self.at(m, pos[sel], names).items():
                    got[name][..., sel] = a
        return got
