"""Robustness campaigns' simulator: many samples (vehicle, gains, disturbances, control rate)
of :func:`smc_offboard.sim.loop.simulate` at once.

:func:`run_scalar` is the reference (the scalar simulator, one sample); :func:`run_batch`
steps every batchable sample together on numpy arrays of shape (N,) and gives the same
:class:`Outcome` per sample (tests: ``tests/test_batch.py``); what it cannot vectorise
(:func:`batchable` is False) runs through :func:`run_scalar`.
"""

from smc_offboard.batch.engine import batchable, run_batch
from smc_offboard.batch.setup import BOUND_M, Outcome, SimSetup, run_scalar

__all__ = ["BOUND_M", "Outcome", "SimSetup", "batchable", "run_batch", "run_scalar"]
