"""The sines and cosines of a row's Euler angles, computed once for the batch engine."""

from __future__ import annotations

from collections.abc import Sequence

from smc_offboard.batch.arrays import Arr, sincos

#: Other arrays whose sines and cosines a Trig keeps (the latest; RK4's stages ask for 3).
_OTHERS = 6


class Trig:
    """sin and cos of given arrays (the row's phi, theta, psi), each pair computed at its first
    use (:func:`~smc_offboard.batch.arrays.sincos`), handed to the scalar functions that take
    ``sin=`` and ``cos=``: the same array object gives the stored values (the row's state is
    read by the controllers and by RK4's first stage), any other array numpy's values, its pair
    kept for the next ask (the scalar functions take the sine and the cosine of each angle; the
    arrays are not written while a Trig is in use). A control class on an index subset gets the
    subset of the values."""

    def __init__(self, angles: Sequence[Arr], sins: list[Arr] | None = None,
                 coss: list[Arr] | None = None) -> None:
        self._a = tuple(angles)
        self._sc: list[tuple[Arr, Arr] | None] = (
            [None] * len(self._a) if sins is None or coss is None else list(zip(sins, coss)))
        self._others: list[tuple[Arr, Arr, Arr]] = []

    def _pair(self, a: Arr) -> tuple[Arr, Arr]:
        for i, b in enumerate(self._a):
            if a is b:
                v = self._sc[i]
                if v is None:
                    v = self._sc[i] = sincos(a)
                return v
        for b, s, c in self._others:
            if a is b:
                return s, c
        s, c = sincos(a)
        if len(self._others) >= _OTHERS:
            del self._others[0]
        self._others.append((a, s, c))
        return s, c

    def sin(self, a: Arr) -> Arr:
        return self._pair(a)[0]

    def cos(self, a: Arr) -> Arr:
        return self._pair(a)[1]

    def subset(self, sel: Arr, angles: Sequence[Arr]) -> Trig:
        """The values at ``sel`` for ``angles`` (this trig's angles at ``sel``; each pair is
        computed for all of them first, as the row's other readers need it)."""
        pairs = [self._pair(a) for a in self._a]
        return Trig(angles, [s[sel] for s, _ in pairs], [c[sel] for _, c in pairs])
