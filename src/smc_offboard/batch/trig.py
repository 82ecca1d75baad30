"""The sines and cosines of a row's Euler angles, computed once for the batch engine."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from smc_offboard.batch.arrays import Arr


class Trig:
    """sin and cos of given arrays (the row's phi, theta, psi) computed once, handed to the
    scalar functions that take ``sin=`` and ``cos=``: the same array object gives the stored
    values (the row's state is read by the controllers and by RK4's first stage), any other
    array numpy's. A control class on an index subset gets the subset of the values."""

    def __init__(self, angles: Sequence[Arr], sins: list[Arr] | None = None,
                 coss: list[Arr] | None = None) -> None:
        self._a = tuple(angles)
        self._s = [np.sin(a) for a in angles] if sins is None else sins
        self._c = [np.cos(a) for a in angles] if coss is None else coss

    def sin(self, a: Arr) -> Arr:
        for b, v in zip(self._a, self._s):
            if a is b:
                return v
        return np.sin(a)

    def cos(self, a: Arr) -> Arr:
        for b, v in zip(self._a, self._c):
            if a is b:
                return v
        return np.cos(a)

    def subset(self, sel: Arr, angles: Sequence[Arr]) -> Trig:
        """The values at ``sel`` for ``angles`` (this trig's angles at ``sel``)."""
        return Trig(angles, [v[sel] for v in self._s], [v[sel] for v in self._c])
