"""``px4_cascade``'s control class of a batch group (:mod:`smc_offboard.batch.group`)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from smc_offboard.batch.arrays import Arr
from smc_offboard.batch.cascade import Cascade
from smc_offboard.batch.control_class import ControlClass
from smc_offboard.batch.setup import SimSetup
from smc_offboard.batch.trig import Trig
from smc_offboard.core.params import VehicleParams
from smc_offboard.model.dynamics import rotation

_rotation: Any = rotation  # called with arrays (its hints say float)


class CascadeClass(ControlClass):
    """``px4_cascade`` for a control class (:mod:`smc_offboard.batch.cascade`): onboard, on the
    truth at the control rate, the reference as received (instant)."""

    def __init__(self, setups: Sequence[SimSetup], idx: Arr | None,
                 models: Sequence[VehicleParams], plants: Sequence[VehicleParams]) -> None:
        super().__init__(setups, idx, models, plants)
        self.law = Cascade(setups, [s.vehicle for s in setups], self.period)

    def reset(self) -> None:
        super().reset()
        self.law.reset(self.n_samples)

    def control(self, t: float, x: list[Arr], trig: Trig, d: dict[int, Arr]) -> tuple[
            Arr, Arr, Arr, Arr]:
        r = self.ref if self.ref is not None else self.traj(t)
        rows = _rotation(x[9], x[10], x[11], trig.sin, trig.cos)
        vel = [a0 * x[3] + a1 * x[4] + a2 * x[5] for a0, a1, a2 in rows]
        cmd, self.phi_ref, self.theta_ref = self.law.update(x, vel, r, self.period)
        return cmd
