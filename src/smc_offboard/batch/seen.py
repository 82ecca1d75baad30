"""What a control class's law reads on a control step: ``sim.loop``'s
:class:`~smc_offboard.core.types.VehicleState` on arrays (the truth, or the estimate of
:mod:`smc_offboard.batch.estimate`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from smc_offboard.batch.arrays import Arr
from smc_offboard.batch.trig import Trig
from smc_offboard.model.dynamics import euler_rates, rotation

# The scalar code, called with arrays of shape (N,) (its hints say float).
_rotation: Any = rotation
_euler_rates: Any = euler_rates

Vec = tuple[Arr, Arr, Arr]


@dataclass
class Seen:
    """A VehicleState per sample: position, world-frame velocity, attitude, body rates, the
    measured Euler rates (None: the law rebuilds them) and ``trig``, the sines and cosines of
    the attitude."""

    pos: Vec
    vel: Vec
    euler: Vec
    rates: Vec
    euler_rates: Vec | None
    trig: Trig
    stacked: Arr | None = field(default=None, repr=False, compare=False)  # of_stack's array

    @classmethod
    def of_truth(cls, x: list[Arr], trig: Trig, d: dict[int, Arr], measured: bool) -> Seen:
        """``sim.loop``'s truth of plant state ``x`` (``to_vehicle_state``; with ``measured``
        the true Euler rates plus the disturbance's, as ``_PythonLoop._truth``)."""
        phi, th, psi = x[9], x[10], x[11]
        rows = _rotation(phi, th, psi, trig.sin, trig.cos)
        vel = tuple(a0 * x[3] + a1 * x[4] + a2 * x[5] for a0, a1, a2 in rows)
        rates = None
        if measured:
            er = _euler_rates((phi, th, psi), (x[6], x[7], x[8]), trig.sin, trig.cos)
            rates = tuple(er[i] + d[9 + i] if 9 + i in d else er[i] for i in range(3))
        return cls((x[0], x[1], x[2]), vel, (phi, th, psi), (x[6], x[7], x[8]),  # type: ignore[arg-type]
                   rates, trig)  # type: ignore[arg-type]

    def stack(self) -> Arr:
        """(12, N), or (15, N) with the Euler rates: position, velocity, attitude, rates (the
        array :meth:`of_stack` was given, not to be written)."""
        if self.stacked is not None:
            return self.stacked
        parts = [*self.pos, *self.vel, *self.euler, *self.rates]
        if self.euler_rates is not None:
            parts += self.euler_rates
        return np.array(parts)

    @classmethod
    def of_stack(cls, s: Arr) -> Seen:
        """The inverse of :meth:`stack` (the sines and cosines computed afresh)."""
        euler = (s[6], s[7], s[8])
        return cls((s[0], s[1], s[2]), (s[3], s[4], s[5]), euler, (s[9], s[10], s[11]),
                   (s[12], s[13], s[14]) if len(s) == 15 else None, Trig(euler), s)

    def plant_like(self) -> list[Any]:
        """The plant state's list layout with the body velocity left out (position, rates and
        attitude at their places), for laws written on plant states."""
        return [*self.pos, None, None, None, *self.rates, *self.euler]


class RowTruth:
    """The truth stack (:meth:`Seen.stack` of :meth:`Seen.of_truth`) of a group's whole state at
    a row, computed once for every control class that pushes it (each takes its columns)."""

    def __init__(self) -> None:
        self.row = -1
        self.stacks: dict[bool, Arr] = {}

    def stack(self, k: int, x: list[Arr], trig: Trig | None, d: dict[int, Arr],
              measured: bool) -> Arr:
        """Row k's truth of plant state ``x`` (all the group's samples; ``trig`` its angles'):
        (12 or 15, N)."""
        assert trig is not None
        if k != self.row:
            self.row, self.stacks = k, {}
        got = self.stacks.get(measured)
        if got is None:
            got = self.stacks[measured] = Seen.of_truth(x, trig, d, measured).stack()
        return got
