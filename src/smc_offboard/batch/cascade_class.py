"""``px4_cascade``'s control class of a batch group (:mod:`smc_offboard.batch.group`)."""

from __future__ import annotations

from collections.abc import Sequence

from smc_offboard.batch.arrays import Arr
from smc_offboard.batch.cascade import Cascade
from smc_offboard.batch.control_class import ControlClass
from smc_offboard.batch.seen import Seen
from smc_offboard.batch.setup import SimSetup
from smc_offboard.core.params import VehicleParams


class CascadeClass(ControlClass):
    """``px4_cascade`` for a control class (:mod:`smc_offboard.batch.cascade`): onboard, on what
    it sees (the truth or the estimate) at the control rate, the reference as received
    (instant)."""

    def __init__(self, setups: Sequence[SimSetup], idx: Arr | None,
                 models: Sequence[VehicleParams], plants: Sequence[VehicleParams]) -> None:
        super().__init__(setups, idx, models, plants)
        self.law = Cascade(setups, [s.vehicle for s in setups], self.period)

    def reset(self) -> None:
        super().reset()
        self.law.reset(self.n_samples)

    def control(self, t: float, seen: Seen) -> tuple[Arr, Arr, Arr, Arr]:
        r = self.ref if self.ref is not None else self.traj(t)
        cmd, self.phi_ref, self.theta_ref = self.law.update(seen.plant_like(), list(seen.vel), r,
                                                            self.period)
        return cmd
