"""Control laws: pure computation, no I/O (sockets, clock, YAML, plots).

Every controller has ``reset()`` and ``update(t, state, reference, dt) -> (Command,
ControlStatus)``. ``onboard`` says where it runs: an offboard law (the paper's three and
``sosmc_hw``) sees the state after the telemetry link, an onboard one (``px4_cascade``, the
autopilot's own loops) sees the estimate directly and receives only the reference over the link.
"""

from __future__ import annotations

from typing import Any, Protocol

from smc_offboard.control.sliding import PAPER_CONTROLLERS, SlidingModeController, make_sliding
from smc_offboard.core.params import PositionLoopParams, VehicleParams
from smc_offboard.core.types import Command, ControlStatus, Reference, VehicleState

#: Every controller, as named on the command line, in files and in the metrics JSON.
CONTROLLERS = (*PAPER_CONTROLLERS, "sosmc_hw", "px4_cascade")


class Controller(Protocol):
    name: str
    onboard: bool

    def reset(self) -> None: ...

    def update(self, t: float, s: VehicleState, r: Reference, dt: float) -> tuple[
            Command, ControlStatus]: ...


def make_controller(name: str, gains: Any, vehicle: VehicleParams,
                    position_loop: PositionLoopParams) -> Controller:
    """The controller ``name`` from its gains file's object (``params.load_gains(name)``)."""
    if name in PAPER_CONTROLLERS:
        return make_sliding(name, gains, vehicle, position_loop)
    if name == "sosmc_hw":
        from smc_offboard.control.sosmc_hw import HardwareSOSMC
        return HardwareSOSMC(gains, vehicle, position_loop)
    if name == "px4_cascade":
        from smc_offboard.control.px4_cascade import PX4Cascade
        return PX4Cascade(gains, vehicle)
    raise ValueError(f"unknown controller {name!r} (one of {', '.join(CONTROLLERS)})")


__all__ = ["CONTROLLERS", "PAPER_CONTROLLERS", "Controller", "SlidingModeController",
           "make_controller"]
