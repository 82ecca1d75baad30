"""A control class's numbers that depend on the control period, per sample at each multiple
of its period (an offboard law stepped over the periods since its last message), each
sample's computed at its first need."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from smc_offboard.batch.arrays import Arr

#: ``compute(steps, samples)``: the numbers of those samples (positions in the class) at
#: ``steps`` periods, each of shape (..., len(samples)).
Compute = Callable[[int, list[int]], dict[str, Arr]]
#: Where the numbers of a set of names sit in a block of rows: the rows of the packed table
#: (a slice, or their indices), and each name's rows in the block and leading shape.
Rows = tuple[slice | Arr, dict[str, tuple[int, int, tuple[int, ...]]]]


class PeriodTable:
    """The numbers of N samples at each multiple of their periods, by name: one array of rows
    (every number of every name, (rows, N)) per multiple, so that the numbers of some samples
    are one gather."""

    def __init__(self, n_samples: int, compute: Compute, first: Sequence[str] = ()) -> None:
        """``first``: the names asked for together most (their rows first, one slice)."""
        self.n_samples, self.compute, self.first = n_samples, compute, tuple(first)
        self.tables: dict[int, tuple[Arr, Arr]] = {}
        self.layout: dict[str, tuple[int, int, tuple[int, ...]]] = {}
        self._rows: dict[tuple[str, ...] | None, Rows] = {}

    def _table(self, steps: int, pos: Arr) -> Arr:
        """The packed table at ``steps`` periods, its samples at ``pos`` computed."""
        hit = self.tables.get(steps)
        done = None if hit is None else hit[1]
        new = pos if done is None else pos[~done[pos]]
        if not len(new):
            assert hit is not None
            return hit[0]
        got = self.compute(steps, new.tolist())
        if not self.layout:
            lo = 0
            for name in (*self.first, *(n for n in got if n not in self.first)):
                v = got[name]
                size = math.prod(v.shape[:-1])
                self.layout[name] = (lo, lo + size, v.shape[:-1])
                lo += size
        if hit is None:
            hit = self.tables[steps] = (np.zeros((sum(b - a for a, b, _ in
                                                      self.layout.values()), self.n_samples)),
                                        np.zeros(self.n_samples, dtype=bool))
        table, done = hit
        for name, v in got.items():
            lo, hi, _ = self.layout[name]
            table[lo:hi, new] = v.reshape(hi - lo, len(new))
        done[new] = True
        return table

    def _rows_of(self, names: Sequence[str] | None) -> Rows:
        """The rows of ``names`` (None: all) and their places in a block of them."""
        key = None if names is None else tuple(names)
        hit = self._rows.get(key)
        if hit is None:
            chosen = list(self.layout) if key is None else key
            rows = np.concatenate([np.arange(*self.layout[n][:2]) for n in chosen])
            at, places = 0, {}
            for n in chosen:
                lo, hi, shape = self.layout[n]
                places[n] = (at, at + hi - lo, shape)
                at += hi - lo
            contiguous = bool((np.diff(rows) == 1).all()) if len(rows) else True
            sel = slice(int(rows[0]), int(rows[-1]) + 1) if contiguous and len(rows) else rows
            hit = self._rows[key] = (sel, places)
        return hit

    def _block(self, steps: int, pos: Arr, names: Sequence[str] | None) -> tuple[Arr, Rows]:
        table = self._table(steps, pos)
        rows = self._rows_of(names)
        sel = rows[0]
        block = table[sel, pos] if isinstance(sel, slice) else table[sel[:, None], pos]
        return block, rows

    @staticmethod
    def _unpack(block: Arr, rows: Rows) -> dict[str, Arr]:
        n = block.shape[1]
        return {name: block[lo:hi].reshape(*shape, n) for name, (lo, hi, shape) in
                rows[1].items()}

    def at(self, steps: int, pos: Arr, names: Sequence[str] | None = None) -> dict[str, Arr]:
        """The numbers (those of ``names``, None: all) of the samples at ``pos`` at ``steps``
        periods (views of one copy)."""
        return self._unpack(*self._block(steps, pos, names))

    def mixed(self, pos: Arr, steps: Arr, names: Sequence[str] | None = None) -> dict[str, Arr]:
        """The numbers (of ``names``, None: all) of the samples at ``pos``, each at its
        ``steps`` periods."""
        block, rows = self._block(1, pos, names)
        other = steps != 1
        if other.any():
            for m in np.unique(steps[other]).tolist():
                sel = steps == m
                block[:, sel] = self._block(m, pos[sel], names)[0]
        return self._unpack(block, rows)
