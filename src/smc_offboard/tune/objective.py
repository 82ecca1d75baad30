"""The robust objective of ``smc-sim tune`` from the batch outcomes (numbers only: no flight).

Per flight the error is the max-axis RMSE, max(RMSE x, y, z) (m); a flight that left the
engine's bound (10 m, or a non-finite state) counts ``BOUND_M (2 - steps / total)``: worse than
any bounded flight, and worse the earlier it diverged, so that CMA-ES still ranks such
candidates. Per scenario the robust error is mean + 2 std over the draws (std with ddof = 1;
one draw: its error); the objective J is the mean of the scenarios' robust errors (each
scenario's spread taken within it, not between scenarios).

Constraints, on the means over all of a candidate's flights: the share of commands the mixer
had to change at most ``saturation_max``; the thrust command's total variation, divided by the
hover thrust m g, at most ``thrust_tv_max_1_s`` (per second). A candidate that breaks one is
penalised by ``PENALTY_M`` per unit of relative excess (v = sum of max(0, value / limit - 1)):
f = J + PENALTY_M v, continuous, so the search slides back to the feasible side.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smc_offboard.batch.setup import BOUND_M
from smc_offboard.tune.config import Limits

#: Objective added per unit of relative constraint excess (m).
PENALTY_M = 1.0


@dataclass(frozen=True)
class FlightArrays:
    """A batch's flights of one scenario as arrays of shape (candidates, draws)."""

    rmse_xyz: np.ndarray
    """(..., 3): RMSE of x, y, z (m; inf for an unbounded flight)."""
    bounded: np.ndarray
    steps: np.ndarray
    total_steps: int
    saturated_fraction: np.ndarray
    thrust_tv_1_s: np.ndarray
    """Thrust total variation / (m g) per second."""


def flight_error(f: FlightArrays) -> np.ndarray:
    """Max-axis RMSE per flight, the bound-based penalty for an unbounded one (docstring)."""
    worst = BOUND_M * (2.0 - np.asarray(f.steps, dtype=float) / max(f.total_steps, 1))
    with np.errstate(invalid="ignore"):
        err = np.max(f.rmse_xyz, axis=-1)
    return np.where(f.bounded & np.isfinite(err), err, worst)


def robust(err: np.ndarray) -> np.ndarray:
    """mean + 2 std over the last axis (the draws; ddof = 1, one draw: itself)."""
    if err.shape[-1] < 2:
        return err[..., 0].astype(float)
    return np.mean(err, axis=-1) + 2.0 * np.std(err, axis=-1, ddof=1)


@dataclass(frozen=True)
class Score:
    """Per candidate: J, the constraint means and excess, and f = J + PENALTY_M v."""

    robust_by_scenario: np.ndarray
    """(scenarios, candidates)."""
    objective: np.ndarray
    saturation: np.ndarray
    thrust_tv: np.ndarray
    violation: np.ndarray
    penalised: np.ndarray


def score(per_scenario: list[FlightArrays], limits: Limits) -> Score:
    """The objective of each candidate over the scenarios' flights (module docstring)."""
    rob = np.array([robust(flight_error(f)) for f in per_scenario])
    j = np.mean(rob, axis=0)
    sat = np.mean(np.concatenate([f.saturated_fraction for f in per_scenario], axis=-1),
                  axis=-1)
    tv = np.mean(np.concatenate([f.thrust_tv_1_s for f in per_scenario], axis=-1), axis=-1)
    v = (np.maximum(0.0, sat / limits.saturation_max - 1.0)
         + np.maximum(0.0, tv / limits.thrust_tv_max_1_s - 1.0))
    return Score(rob, j, sat, tv, v, j + PENALTY_M * v)
