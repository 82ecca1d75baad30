"""A scenario disturbance of a group's samples as arrays (:mod:`smc_offboard.batch.engine`)."""

from __future__ import annotations

import copy
from typing import Any

import numpy as np

from smc_offboard.batch.arrays import Arr
from smc_offboard.batch.arrays import col as _col
from smc_offboard.core.params import PulseDisturbance
from smc_offboard.model.dynamics import FIRST_CHANNEL_EQ


class DisturbanceArrays:
    """One disturbance of the group's scenarios, its numbers per sample."""

    def __init__(self, ds: list[Any]) -> None:
        d0 = ds[0]
        self.pulse = isinstance(d0, PulseDisturbance)
        self.channels = [c - FIRST_CHANNEL_EQ for c in d0.channels]
        self.amplitude = _col([d.amplitude for d in ds])
        if self.pulse:
            self.start, self.stop = _col([d.start_s for d in ds]), _col([d.stop_s for d in ds])
        else:
            self.omega = _col([d.omega_rad_s for d in ds])
            self.phase = _col([d.phase_rad for d in ds])

    def take(self, pos: Arr) -> DisturbanceArrays:
        """This disturbance for the samples at ``pos`` only."""
        out = copy.copy(self)
        for name in ("amplitude", "start", "stop", "omega", "phase"):
            if hasattr(self, name):
                setattr(out, name, getattr(self, name)[pos])
        return out

    def value(self, t: float) -> Arr:
        """:func:`smc_offboard.sim.disturbances.make_disturbance`'s value per sample."""
        if self.pulse:
            return np.where((self.start <= t) & (t < self.stop), self.amplitude, 0.0)
        return self.amplitude * np.sin(self.omega * t + self.phase)
