"""Candidates x draws x scenarios flown as one batch: in this process, or on Dask workers as a
campaign's chunks are (:func:`smc_offboard.campaign.runner.dask_client`: an embedded
LocalCluster, or an existing scheduler).

A task is one scenario's flights (or a share of its candidates, when there are more workers than
scenarios): the engine steps a group's samples together, and its cost per plant row hardly
grows with the samples (about 1 ms a row under ``field`` for 4 or 100 of them on this machine),
so a scenario is not split further.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator, Sequence
from contextlib import AbstractContextManager, contextmanager, nullcontext
from typing import Any

import numpy as np

from smc_offboard.batch import SimSetup, run_batch_commands
from smc_offboard.core.params import ParamError, SOSMCHWGains
from smc_offboard.tune.objective import FlightArrays


def fly(base: Sequence[SimSetup], gains: Sequence[SOSMCHWGains]) -> dict[str, np.ndarray]:
    """Every candidate on every draw of one scenario: arrays of shape (candidates, draws)."""
    flights = [dataclasses.replace(s, gains=g) for g in gains for s in base]
    try:
        res = run_batch_commands(flights)
    except ValueError as exc:
        raise ParamError(f"smc-sim tune: {exc}") from None
    shape = (len(gains), len(base))
    out = {"rmse_xyz": np.array([[r.outcome.rmse[a] for a in "xyz"] for r in res]),
           "bounded": np.array([r.outcome.bounded for r in res]),
           "steps": np.array([r.outcome.steps for r in res]),
           "saturated_fraction": np.array([r.saturated_fraction for r in res]),
           "thrust_tv_1_s": np.array([r.thrust_tv_n_s / (s.vehicle.mass_kg
                                                        * s.vehicle.gravity_m_s2)
                                      for r, s in zip(res, flights, strict=True)])}
    return {k: v.reshape(shape + v.shape[1:]) for k, v in out.items()}


def _arrays(parts: list[dict[str, np.ndarray]], total_steps: int) -> FlightArrays:
    cat = {k: np.concatenate([p[k] for p in parts], axis=0) for k in parts[0]}
    return FlightArrays(cat["rmse_xyz"], cat["bounded"], cat["steps"], total_steps,
                        cat["saturated_fraction"], cat["thrust_tv_1_s"])


class Evaluator:
    """Flies batches; ``client`` None: in this process."""

    def __init__(self, client: Any = None) -> None:
        self.client = client
        self.workers = 1 if client is None else max(
            1, len(client.scheduler_info()["workers"]))

    def run(self, base: Sequence[Sequence[SimSetup]],
            gains: Sequence[SOSMCHWGains]) -> list[FlightArrays]:
        """Per scenario (``base[k]``: its draws' setups), the flights of every candidate."""
        split = max(1, math.ceil(self.workers / max(1, len(base))))
        size = math.ceil(len(gains) / split)
        jobs = [(k, list(gains[lo:lo + size])) for k in range(len(base))
                for lo in range(0, len(gains), size)]
        if self.client is None:
            results = [fly(base[k], g) for k, g in jobs]
        else:
            futures = [self.client.submit(fly, list(base[k]), g, pure=False) for k, g in jobs]
            results = self.client.gather(futures)
        out = []
        for k in range(len(base)):
            parts = [r for (kk, _), r in zip(jobs, results, strict=True) if kk == k]
            out.append(_arrays(parts, base[k][0].steps))
        return out


@contextmanager
def evaluator(workers: int, scheduler: str | None) -> Iterator[Evaluator]:
    """``workers`` 0 and no scheduler: in-process; else a Dask client (the campaign's)."""
    ctx: AbstractContextManager[Any]
    if workers == 0 and scheduler is None:
        ctx = nullcontext(None)
    else:
        from smc_offboard.campaign.runner import dask_client

        ctx = dask_client(workers or None, scheduler)
    with ctx as client:
        yield Evaluator(client)
