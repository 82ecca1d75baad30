"""Robustness campaigns' simulator: many samples (vehicle, gains, disturbances, control rate)
of :func:`smc_offboard.sim.loop.simulate` at once.

:func:`run_scalar` is the reference (the scalar simulator, one sample); :func:`run_batch`
steps every batchable sample together on numpy arrays of shape (N,) and gives the same
:class:`Outcome` per sample (tests: ``tests/test_batch.py``); what it cannot vectorise
(:func:`batchable` is False) runs through :func:`run_scalar`; :func:`run_apart` flies lone
flights through the compiled scalar loop where numba is there. :func:`run_batch_commands` adds,
per flight, the saturated share of the law's commands and their thrust's total variation (the
tuner's constraints: :mod:`smc_offboard.batch.commands`); :func:`run_batch_histories` each
flight's history columns, ``simulate``'s row for row (``smc-sim bench``'s records:
:mod:`smc_offboard.batch.history`).
"""

from smc_offboard.batch.commands import CommandOutcome, run_batch_commands
from smc_offboard.batch.engine import batchable, run_apart, run_batch
from smc_offboard.batch.history import FlightHistory, run_batch_histories
from smc_offboard.batch.setup import BOUND_M, Outcome, SimSetup, run_scalar

__all__ = ["BOUND_M", "CommandOutcome", "FlightHistory", "Outcome", "SimSetup", "batchable",
           "run_apart", "run_batch", "run_batch_commands", "run_batch_histories", "run_scalar"]
