"""``smc-sim bench``'s grid (:mod:`smc_offboard.sim.bench`) flown in the batch engine: each
run's history (:func:`smc_offboard.batch.history.run_batch_histories`, row for row
``simulate``'s) made into the same record by :func:`smc_offboard.sim.bench.record`
(``tests/test_bench_batch.py``). What :func:`~smc_offboard.batch.batchable` refuses (gains that
do not fit their controller's batch law, e.g. ``sosmc_hga`` with plain SOSMC gains from a
``--params`` directory; nothing of the default grid) runs through
:func:`smc_offboard.sim.bench.run_one`.

The batchable runs go in chunks fixed by the grid alone (:func:`plan`), on at most two
processes, so the records do not depend on the number of workers. A record's ``wall_s`` is
the flight's share of its chunk's wall time.
"""

from __future__ import annotations

import concurrent.futures as cf
import os
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from smc_offboard.batch.engine import batchable, group_key
from smc_offboard.batch.history import run_batch_histories
from smc_offboard.batch.setup import SimSetup
from smc_offboard.conditions import load_conditions
from smc_offboard.core import params
from smc_offboard.sim.bench import (
    BenchSpec,
    RunKey,
    check,
    record,
    run_keys,
    run_one,
    split_condition,
)
from smc_offboard.sim.loop import decimation_for

#: Processes at most (the issue's 2-core machine).
MAX_WORKERS = 2

Job = Callable[[Sequence[RunKey], BenchSpec], list[dict[str, Any]]]


def setup_of(key: RunKey, spec: BenchSpec) -> SimSetup:
    """The run's ``simulate`` inputs (those of :func:`smc_offboard.sim.bench.run_one`)."""
    d = spec.params_dir
    sc = params.load_scenario(key.scenario, d)
    cname, vehicle = split_condition(key.condition)
    return SimSetup(sc, key.controller, params.load_gains(key.controller, d),
                    params.load_vehicle(d, vehicle or spec.vehicle), params.load_position_loop(d),
                    spec.actuator, decimation_for(sc, spec.rate_hz), spec.euler_rates,
                    load_conditions(cname, d), key.seed)


def run_batched(keys: Sequence[RunKey], spec: BenchSpec) -> list[dict[str, Any]]:
    """The records of batchable runs, flown together (one engine group per trajectory)."""
    flights = run_batch_histories([setup_of(k, spec) for k in keys])
    return [record(k, spec, f.history, f.failed, f.wall_s, f.control_rate_hz, f.link)
            for k, f in zip(keys, flights, strict=True)]


def run_unbatched(keys: Sequence[RunKey], spec: BenchSpec) -> list[dict[str, Any]]:
    """The records of runs the batch engine does not take, one ``simulate`` each."""
    return [run_one(k, spec) for k in keys]


def plan(keys: Sequence[RunKey], spec: BenchSpec) -> tuple[list[list[int]], list[int]]:
    """(the batch chunks, each a list of places in ``keys``, costliest first; the places of
    the runs that are not batchable). Each engine group (one trajectory, step and duration) is
    split by controller into two chunks of about equal runs: a group's cost per row grows with
    its controllers (one control class each) far more than with its samples."""
    groups: dict[tuple[Any, ...], dict[str, list[int]]] = {}
    scalar, rows = [], {}
    for i, k in enumerate(keys):
        s = setup_of(k, spec)
        if batchable(s):
            gk = group_key(s)
            groups.setdefault(gk, {}).setdefault(k.controller, []).append(i)
            rows[gk] = s.steps
        else:
            scalar.append(i)
    chunks: list[tuple[float, list[int]]] = []
    for gk, by_ctrl in groups.items():
        parts = list(by_ctrl.values())
        sizes = np.cumsum([len(p) for p in parts])
        cut = int(np.argmin(np.abs(sizes[:-1] - sizes[-1] / 2))) + 1 if len(parts) > 1 else 1
        for half in (parts[:cut], parts[cut:]):
            if half:
                chunks.append((rows[gk] * (len(half) + 0.5), [i for p in half for i in p]))
    chunks.sort(key=lambda c: -c[0])
    return [c for _, c in chunks], scalar


def run(spec: BenchSpec, workers: int | None = None,
        progress: Callable[[int, int], None] | None = None) -> list[dict[str, Any]]:
    """Every run of the grid, in grid order (:func:`smc_offboard.sim.bench.run`'s records): the
    chunks of :func:`plan`, then the runs that are not batchable, on ``workers`` processes, at
    most :data:`MAX_WORKERS` (1: in this process)."""
    check(spec)
    keys = run_keys(spec)
    chunks, scalar = plan(keys, spec)
    jobs: list[tuple[list[int], Job]] = [(c, run_batched) for c in chunks]
    jobs += [([i], run_unbatched) for i in scalar]
    workers = min(MAX_WORKERS, workers or os.cpu_count() or 1)
    records: list[dict[str, Any] | None] = [None] * len(keys)
    done = 0

    def put(places: list[int], recs: list[dict[str, Any]]) -> None:
        nonlocal done
        for i, r in zip(places, recs, strict=True):
            records[i] = r
        done += len(places)
        if progress:
            progress(done, len(keys))

    if workers == 1:
        for places, fn in jobs:
            put(places, fn([keys[i] for i in places], spec))
    else:
        with cf.ProcessPoolExecutor(max_workers=workers) as pool:
            futures = {pool.submit(fn, [keys[i] for i in places], spec): places
                       for places, fn in jobs}
            for fut in cf.as_completed(futures):
                put(futures[fut], fut.result())
    return [r for r in records if r is not None]
