"""The robust objective of ``smc-sim tune`` from the batch outcomes (numbers only: no flight).

Per flight the error is the max-axis RMSE, max(RMSE x, y, z) (m); a flight that left the
engine's bound (10 m, or a non-finite state) counts ``BOUND_M (2 - steps / total)``: worse than
any bounded flight, and worse the earlier it diverged, so that CMA-ES still ranks such
candidates. Per scenario the robust error is mean + 2 std over the draws (std with ddof = 1;
one draw: its error); the objective J is the mean of the scenarios' robust errors (each
scenario's spread taken within it, not between scenarios).

Constraints, on the means over all of a candidate's flights: the share of commands the mixer
had to change at most ``saturation_max``; the thrust command's total variation, divided by the
hover thrust m g, at most ``thrust_tv_max_1_s`` (per second). Given a reference candidate r
(the start gains, flown on the same draws), two more, relative to it:

* (O1) per scenario k, the robust error R_k(c) <= ``scenario_max`` R_k(r): no scenario worse;
* (O2) per scenario k and axis a, the nominal flight's RMSE (the vehicle file as the plant,
  ideal conditions: the flight the gains were not tuned robust for) e_ka(c) <=
  ``nominal_max`` max(e_ka(r), ``nominal_floor_m``): no axis worse where the vehicle flies as
  its file says (an axis under the floor may grow to it). A nominal flight that left the bound
  counts ``BOUND_M (2 - steps / total)`` on every axis.

A candidate that breaks one is penalised by P per unit of relative excess
(v = sum over the constraints, scenarios and axes of max(0, value / limit - 1)):
f = J + P v, continuous, so the search slides back to the feasible side. P is ``PENALTY_M``,
or ``PENALTY_REF`` J(r) where that is more: on a vehicle whose draws diverge (J of metres) a
fixed 1 m per unit let a 25 % worse nominal axis cost less than the draws it won.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smc_offboard.batch.setup import BOUND_M
from smc_offboard.tune.config import Limits

#: Objective added per unit of relative constraint excess (m), at least.
PENALTY_M = 1.0
#: ... or this many times the reference candidate's objective, where that is more.
PENALTY_REF = 10.0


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


def axis_error(f: FlightArrays) -> np.ndarray:
    """(..., 3): RMSE per axis, the bound-based penalty on every axis of an unbounded flight."""
    worst = BOUND_M * (2.0 - np.asarray(f.steps, dtype=float) / max(f.total_steps, 1))
    ok = f.bounded[..., None] & np.isfinite(f.rmse_xyz)
    return np.where(ok, f.rmse_xyz, worst[..., None])


def flight_error(f: FlightArrays) -> np.ndarray:
    """Max-axis RMSE per flight, the bound-based penalty for an unbounded one (docstring)."""
    return np.max(axis_error(f), axis=-1)


def columns(f: FlightArrays, sl: slice) -> FlightArrays:
    """The flights of the draws ``sl`` (every candidate's)."""
    return FlightArrays(f.rmse_xyz[:, sl], f.bounded[:, sl], f.steps[:, sl], f.total_steps,
                        f.saturated_fraction[:, sl], f.thrust_tv_1_s[:, sl])


def candidates(f: FlightArrays, idx: list[int]) -> FlightArrays:
    """The flights of the candidates ``idx``, in that order."""
    return FlightArrays(f.rmse_xyz[idx], f.bounded[idx], f.steps[idx], f.total_steps,
                        f.saturated_fraction[idx], f.thrust_tv_1_s[idx])


def split_last(f: FlightArrays) -> tuple[FlightArrays, FlightArrays]:
    """The draws and the last column (the nominal flight, flown in the same batch) apart."""
    return columns(f, slice(None, -1)), columns(f, slice(-1, None))


def robust(err: np.ndarray) -> np.ndarray:
    """mean + 2 std over the last axis (the draws; ddof = 1, one draw: itself)."""
    if err.shape[-1] < 2:
        return err[..., 0].astype(float)
    return np.mean(err, axis=-1) + 2.0 * np.std(err, axis=-1, ddof=1)


@dataclass(frozen=True)
class Score:
    """Per candidate: J, the constraint means and excess, and f = J + P v (module docstring)."""

    robust_by_scenario: np.ndarray
    """(scenarios, candidates)."""
    objective: np.ndarray
    saturation: np.ndarray
    thrust_tv: np.ndarray
    violation: np.ndarray
    penalised: np.ndarray
    nominal_rmse: np.ndarray | None = None
    """(scenarios, candidates, 3): the nominal flight's RMSE per axis (m), if flown."""


def _excess(value: np.ndarray, limit: float | np.ndarray) -> np.ndarray:
    return np.maximum(0.0, value / limit - 1.0)


def relative_excess(rob: np.ndarray, nominal: np.ndarray | None, ref: int,
                    limits: Limits) -> np.ndarray:
    """Per candidate, the excess of (O1) over the scenarios plus that of (O2) over the
    scenarios and axes (``nominal``: (scenarios, candidates, 3) or None)."""
    v = np.sum(_excess(rob, limits.scenario_max * np.maximum(rob[:, ref:ref + 1], 1e-9)),
               axis=0)
    if nominal is not None:
        bound = limits.nominal_max * np.maximum(nominal[:, ref:ref + 1, :],
                                                limits.nominal_floor_m)
        v = v + np.sum(_excess(nominal, bound), axis=(0, 2))
    return v


def score(per_scenario: list[FlightArrays], limits: Limits,
          nominal: list[FlightArrays] | None = None, ref: int | None = None) -> Score:
    """The objective of each candidate over the scenarios' flights (module docstring);
    ``nominal[k]``: scenario k's nominal flight (one column); ``ref``: the reference
    candidate's index of (O1)-(O2) (None: those two not applied)."""
    rob = np.array([robust(flight_error(f)) for f in per_scenario])
    j = np.mean(rob, axis=0)
    sat = np.mean(np.concatenate([f.saturated_fraction for f in per_scenario], axis=-1),
                  axis=-1)
    tv = np.mean(np.concatenate([f.thrust_tv_1_s for f in per_scenario], axis=-1), axis=-1)
    v = _excess(sat, limits.saturation_max) + _excess(tv, limits.thrust_tv_max_1_s)
    nom = None if nominal is None else np.array([axis_error(f)[:, 0, :] for f in nominal])
    penalty = PENALTY_M
    if ref is not None:
        v = v + relative_excess(rob, nom, ref, limits)
        penalty = max(PENALTY_M, PENALTY_REF * float(j[ref]))
    return Score(rob, j, sat, tv, v, j + penalty * v, nom)
