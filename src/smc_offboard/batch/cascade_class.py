"""``px4_cascade``'s control class of a batch group (:mod:`smc_offboard.batch.group`)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from smc_offboard.batch.arrays import Arr
from smc_offboard.batch.cascade import Cascade
from smc_offboard.batch.control_class import ControlClass
from smc_offboard.batch.link import LinkArrays
from smc_offboard.batch.offboard_link import flat_reference, reference_of
from smc_offboard.batch.seen import Seen
from smc_offboard.batch.setup import SimSetup
from smc_offboard.core.params import VehicleParams
from smc_offboard.core.types import Reference


class CascadeClass(ControlClass):
    """``px4_cascade`` for a control class (:mod:`smc_offboard.batch.cascade`): onboard, on what
    it sees (the truth or the estimate) at the control rate (one rate per class), on the
    reference as received over the setpoint link (``sim.loop``'s ``_control_onboard``: sent
    and received on each control step, the last one held)."""

    def __init__(self, setups: Sequence[SimSetup], idx: Arr | None,
                 models: Sequence[VehicleParams], plants: Sequence[VehicleParams]) -> None:
        super().__init__(setups, idx, models, plants)
        self.law = Cascade(setups, [s.vehicle for s in setups], self.period)
        self.ref_link = LinkArrays.of(setups, "setpoints", 12, self.h)
        self.held = np.zeros((12, len(setups)))

    def reset(self) -> None:
        super().reset()
        self.law.reset(self.n_samples)
        if self.ref_link is not None:
            self.ref_link.reset()
            start = np.array(flat_reference(self.traj(0.0)), dtype=float)
            self.held = np.repeat(start[:, None], self.n_samples, axis=1)

    def _received(self, t: float, r: Reference) -> Reference:
        """The reference each sample holds after the row's one is sent at t."""
        link = self.ref_link
        assert link is not None
        everyone = np.arange(self.n_samples)
        link.send(everyone, t, np.broadcast_to(np.array(flat_reference(r), dtype=float)[:, None],
                                               (12, self.n_samples)))
        took, msg = link.receive_picked(t)
        if len(took):
            self.held = self.held.copy()  # the last reference's rows stay as they were
            self.held[:, took] = msg
        return reference_of(self.held)

    def control(self, t: float, seen: Seen) -> tuple[Arr, Arr, Arr, Arr]:
        r = self.ref if self.ref is not None else self.traj(t)
        if self.ref_link is not None:
            r = self._received(t, r)
        cmd, self.phi_ref, self.theta_ref = self.law.update(seen.plant_like(), list(seen.vel), r,
                                                            self.period)
        return cmd
