"""One sample of a robustness campaign: its inputs (:class:`SimSetup`, exactly
:func:`smc_offboard.sim.loop.simulate`'s) and its outcome (:class:`Outcome`), with the reference
evaluation :func:`run_scalar` through the scalar simulator.

The outcome's tracking errors are taken on the plant's true state: ``x, y, z`` against the
reference, ``psi`` wrapped, ``phi, theta`` against the attitude reference the controller
generated (history columns ``phi_ref``, ``theta_ref``). RMSE is the trapezoidal
``sqrt(integral e^2 dt / duration)`` of :mod:`smc_offboard.analysis.metrics`.

A sample is *bounded* while every state is finite and the position error stays within
:data:`BOUND_M`; the first plant row that breaks this ends the sample: ``steps`` is the number of
plant steps taken until then and every RMSE and max error is ``inf``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from smc_offboard.analysis.metrics import tracking_errors
from smc_offboard.conditions import IDEAL, Conditions
from smc_offboard.core.params import PositionLoopParams, Scenario, VehicleParams
from smc_offboard.sim.loop import SimulationDiverged, simulate

#: A flight whose position error leaves this radius (m) counts as diverged.
BOUND_M = 10.0
#: Outcome keys, in this order.
AXES = ("x", "y", "z", "phi", "theta", "psi")


@dataclass(frozen=True)
class SimSetup:
    """Exactly :func:`smc_offboard.sim.loop.simulate`'s inputs."""

    scenario: Scenario
    controller: str
    gains: object
    vehicle: VehicleParams
    position_loop: PositionLoopParams
    actuator: str = "motors"
    decimation: int = 1
    euler_rates: str = "measured"
    conditions: Conditions = IDEAL
    seed: int | None = None

    @property
    def steps(self) -> int:
        """Plant steps of the whole flight (rows - 1)."""
        return int(round(self.scenario.duration_s / self.scenario.ts_s))


@dataclass(frozen=True)
class Outcome:
    rmse: dict[str, float]
    """Keys :data:`AXES`: RMSE of the tracking error (``inf`` when not bounded)."""
    max_abs: dict[str, float]
    """Same keys: max |error| over the flight (``inf`` when not bounded)."""
    bounded: bool
    """Every state finite and |position error| <= :data:`BOUND_M` all flight."""
    steps: int
    """Plant steps simulated (a diverged sample stops at the first row out of bounds)."""


def unbounded(steps: int) -> Outcome:
    inf = {k: math.inf for k in AXES}
    return Outcome(dict(inf), dict(inf), False, steps)


def axis_errors(h: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The tracking errors of :data:`AXES` in a history (see the module docstring)."""
    e = tracking_errors(h)
    return {"x": e["x"], "y": e["y"], "z": e["z"], "phi": h["phi"] - h["phi_ref"],
            "theta": h["theta"] - h["theta_ref"], "psi": e["psi"]}


def first_out_of_bounds(h: Mapping[str, np.ndarray]) -> int | None:
    """The first row whose position error exceeds :data:`BOUND_M` (or is not finite)."""
    ex, ey, ez = h["x"] - h["x_ref"], h["y"] - h["y_ref"], h["z"] - h["z_ref"]
    with np.errstate(all="ignore"):
        bad = np.flatnonzero(~(ex * ex + ey * ey + ez * ez <= BOUND_M * BOUND_M))
    return int(bad[0]) if len(bad) else None


def outcome_of_history(h: Mapping[str, np.ndarray]) -> Outcome:
    """The :class:`Outcome` of a complete (never non-finite) simulator history."""
    rows = len(h["t_s"])
    stop = first_out_of_bounds(h)
    if stop is not None:
        return unbounded(stop)
    t = np.asarray(h["t_s"], dtype=float)
    duration = float(t[-1] - t[0])
    dt = np.diff(t)
    rmse, max_abs = {}, {}
    for k, e in axis_errors(h).items():
        sq = e * e
        rmse[k] = float(np.sqrt(float(np.sum(0.5 * (sq[1:] + sq[:-1]) * dt)) / duration))
        max_abs[k] = float(np.max(np.abs(e)))
    return Outcome(rmse, max_abs, True, rows - 1)


def run_scalar(setup: SimSetup) -> Outcome:
    """The reference outcome: :func:`smc_offboard.sim.loop.simulate` on ``setup``."""
    s = setup
    try:
        r = simulate(s.scenario, s.controller, s.gains, s.vehicle, s.position_loop, s.actuator,
                     s.decimation, euler_rates=s.euler_rates, conditions=s.conditions,
                     seed=s.seed)
    except SimulationDiverged as exc:
        stop = first_out_of_bounds(exc.history) if exc.history else None
        return unbounded(exc.steps if stop is None else min(stop, exc.steps))
    return outcome_of_history(r.history)
