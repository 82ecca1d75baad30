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

from smc_offboard.batch import SimSetup, run_apart, run_batch_commands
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


def fly_apart(base: Sequence[SimSetup], gains: Sequence[SOSMCHWGains]) -> dict[str, np.ndarray]:
    """:func:`fly` for flights that share no batch group (a scenario's whole nominal flight):
    :func:`~smc_offboard.batch.run_apart`, RMSE and bound only (no command statistics: NaN)."""
    flights = [dataclasses.replace(s, gains=g) for g in gains for s in base]
    res = run_apart(flights)
    shape = (len(gains), len(base))
    nan = np.full(len(res), np.nan)
    out = {"rmse_xyz": np.array([[o.rmse[a] for a in "xyz"] for o in res]),
           "bounded": np.array([o.bounded for o in res]),
           "steps": np.array([o.steps for o in res]),
           "saturated_fraction": nan, "thrust_tv_1_s": nan}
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

    def run(self, base: Sequence[Sequence[SimSetup]], gains: Sequence[SOSMCHWGains],
            apart: Sequence[Sequence[SimSetup]] | None = None) -> list[FlightArrays]:
        """Per scenario (``base[k]``: its draws' setups), the flights of every candidate; then,
        given ``apart`` (per scenario, flights that share no batch group: its whole nominal
        flight), theirs by :func:`fly_apart`, each scenario's candidates shared over every
        worker (a lone flight costs its own steps, not a group's rows). All are submitted at
        once, so the lone flights fill the workers the batches leave idle."""
        batched = self._jobs(base, gains, fly, max(1, math.ceil(self.workers / max(1, len(base)))))
        lone = self._jobs(apart or [], gains, fly_apart, self.workers)
        jobs = batched + lone
        if self.client is None:
            results = [fn(rows, g) for _, fn, rows, g in jobs]
        else:
            futures = [self.client.submit(fn, rows, g, pure=False) for _, fn, rows, g in jobs]
            results = self.client.gather(futures)
        nb, out = len(batched), []
        for sets, made, part in ((base, batched, results[:nb]), (apart or [], lone, results[nb:])):
            for k in range(len(sets)):
                got = [r for job, r in zip(made, part, strict=True) if job[0] == k]
                out.append(_arrays(got, sets[k][0].steps))
        return out

    @staticmethod
    def _jobs(base: Sequence[Sequence[SimSetup]], gains: Sequence[SOSMCHWGains], fn: Any,
              split: int) -> list[tuple[int, Any, list[SimSetup], list[SOSMCHWGains]]]:
        """(scenario, function, its setups, a share of the candidates): ``split`` shares."""
        size = math.ceil(len(gains) / split)
        return [(k, fn, list(base[k]), list(gains[lo:lo + size])) for k in range(len(base))
                for lo in range(0, len(gains), size)]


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
