"""The sines and cosines of a row's Euler angles, computed once for the batch engine."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from smc_offboard.batch.arrays import Arr


class Trig:
    """sin and cos of given arrays (the row's phi, theta, psi), each computed at its first use,
    handed to the scalar functions that take ``sin=`` and ``cos=``: the same array object gives
    the stored values (the row's state is read by the controllers and by RK4's first stage),
    any other array numpy's. A control class on an index subset gets the subset of the values."""

    def __init__(self, angles: Sequence[Arr], sins: list[Arr | None] | None = None,
                 coss: list[Arr | None] | None = None) -> None:
        self._a = tuple(angles)
        self._s: list[Arr | None] = [None] * len(self._a) if sins is None else sins
        self._c: list[Arr | None] = [None] * len(self._a) if coss is None else coss

    def sin(self, a: Arr) -> Arr:
        for i, b in enumerate(self._a):
            if a is b:
                v = self._s[i]
                if v is None:
                    v = self._s[i] = np.sin(a)
                return v
        return np.sin(a)

    def cos(self, a: Arr) -> Arr:
        for i, b in enumerate(self._a):
            if a is b:
                v = self._c[i]
                if v is None:
                    v = self._c[i] = np.cos(a)
                return v
        return np.cos(a)

    def subset(self, sel: Arr, angles: Sequence[Arr]) -> Trig:
        """The values at ``sel`` for ``angles`` (this trig's angles at ``sel``; each value is
        computed for all of them first, as the row's other readers need it)."""
        return Trig(angles, [self.sin(a)[sel] for a in self._a],
                    [self.cos(a)[sel] for a in self._a])
