"""Control laws: pure computation, no I/O (sockets, clock, YAML, plots)."""

from smc_offboard.control.sliding import CONTROLLERS, SlidingModeController, make_controller

__all__ = ["CONTROLLERS", "SlidingModeController", "make_controller"]
