"""Run a campaign's chunks on Dask and write them as they finish.

A chunk is ``chunk_size`` samples (all their flights), alike in scenario and control rate
(:data:`~smc_offboard.campaign.spec.CHUNK_LAYOUT`: few, large batch groups); a Dask task builds its
setups from the plan (which carries every loaded parameter object, so a worker reads no file)
and flies them with :func:`smc_offboard.batch.run_batch`. The client writes each finished
chunk to ``DIR/chunks/chunk-NNNNNN.parquet`` (a temporary file, then an atomic rename), so a
campaign interrupted and run again with the same command flies only the chunks that are not
there. ``DIR/campaign.json`` holds the fingerprint of the plan (spec and every parameter
file's values) and of the chunks' layout: a different campaign under the same DIR is refused.

Each chunk depends only on (plan, chunk index), so the rows are the same bit for bit whatever
the number of workers or the cluster.
"""

from __future__ import annotations

import asyncio
import hashlib
import json
import logging
import math
import os
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from smc_offboard.batch import run_batch
from smc_offboard.batch.setup import AXES
from smc_offboard.campaign.spec import CHUNK_LAYOUT, Plan, chunk_key, scenario_of, setups
from smc_offboard.core.params_check import ParamError

#: Per-row metric columns after the parameters.
METRIC_COLUMNS = ("bounded", "success", "steps", *(f"rmse_{a}" for a in AXES),
                  *(f"max_abs_{a}" for a in AXES))
CONNECT_TIMEOUT_S = 10.0
#: A chunk's cost model (:func:`chunk_cost`, in a flight's plant steps): a control step costs
#: LAW_STEP_COST plant steps and each row of a batch group GROUP_ROW_COST, whatever its number
#: of flights (the engine's per-row work). Fitted to field.yaml's eight chunks' times
#: (2026-12-24): 1.2 us per flight-step, 2.9 us per control step, 1.9 ms per group row.
LAW_STEP_COST = 2.5
GROUP_ROW_COST = 1600.0


def fingerprint(plan: Plan) -> str:
    """What the rows and the chunks' files depend on: the plan's values (not the spec file's
    path) and the chunks' layout."""
    text = f"{replace(plan, source='')!r}\nchunks: {CHUNK_LAYOUT}"
    return hashlib.sha256(text.encode()).hexdigest()


def success(plan: Plan, bounded: bool, rmse: dict[str, float]) -> bool:
    """Bounded, and each RMSE the tolerance names at most its limit."""
    return bounded and all(rmse[k] <= v for k, v in plan.spec.tolerance.limits().items())


def run_chunk(plan: Plan, c: int) -> dict[str, list[Any]]:
    """The rows of chunk ``c`` as columns: sample, scenario, controller, condition, the
    parameters, then :data:`METRIC_COLUMNS`."""
    flights = [f for i in plan.chunk(c) for f in setups(plan, i)]
    outcomes = run_batch([f.setup for f in flights])
    cols: dict[str, list[Any]] = {k: [] for k in ("sample", "scenario", "controller",
                                                  "condition")}
    cols.update({p.name: [] for p in plan.parameters})
    cols.update({k: [] for k in METRIC_COLUMNS})
    for f, o in zip(flights, outcomes, strict=True):
        for k in ("sample", "scenario", "controller", "condition"):
            cols[k].append(getattr(f, k))
        for p in plan.parameters:
            cols[p.name].append(f.values[p.name])
        cols["bounded"].append(bool(o.bounded))
        cols["success"].append(success(plan, o.bounded, o.rmse))
        cols["steps"].append(int(o.steps))
        for a in AXES:
            cols[f"rmse_{a}"].append(float(o.rmse[a]))
            cols[f"max_abs_{a}"].append(float(o.max_abs[a]))
    return cols


def chunk_cost(plan: Plan, c: int) -> float:
    """Chunk ``c``'s predicted CPU time in flight-steps: each flight's plant steps x
    (1 + LAW_STEP_COST / decimation) and GROUP_ROW_COST per row of each scenario's group."""
    per_sample = len(plan.spec.controllers) * len(plan.spec.conditions)
    rows: dict[int, int] = {}
    cost = 0.0
    for i in plan.chunk(c):
        sc = scenario_of(plan, i)
        s, dec = chunk_key(plan, i)
        steps = round(sc.duration_s / sc.ts_s)
        rows[s] = max(rows.get(s, 0), steps)
        cost += per_sample * steps * (1.0 + LAW_STEP_COST / dec)
    return cost + GROUP_ROW_COST * sum(rows.values())


def submission_order(plan: Plan, todo: list[int]) -> list[int]:
    """The chunks to fly, the costliest first (:func:`chunk_cost`; longest processing time
    first): the last to finish are short ones, so no worker idles long at the end."""
    cost = {c: chunk_cost(plan, c) for c in todo}
    return sorted(todo, key=lambda c: (-cost[c], c))


def rows_per_chunk(plan: Plan, c: int) -> int:
    return len(plan.chunk(c)) * len(plan.spec.controllers) * len(plan.spec.conditions)


def _table(plan: Plan, cols: dict[str, list[Any]]) -> Any:
    import pyarrow as pa

    types = {"sample": pa.int64(), "scenario": pa.string(), "controller": pa.string(),
             "condition": pa.string(), "bounded": pa.bool_(), "success": pa.bool_(),
             "steps": pa.int64()}
    return pa.table({k: pa.array(v, types.get(k, pa.float64())) for k, v in cols.items()})


def chunk_path(out: Path, c: int) -> Path:
    return out / "chunks" / f"chunk-{c:06d}.parquet"


def _done(plan: Plan, out: Path) -> set[int]:
    """Chunks already written whole (a damaged or short file is flown again)."""
    import pyarrow.parquet as pq

    done = set()
    for c in range(plan.n_chunks):
        p = chunk_path(out, c)
        if p.is_file():
            try:
                if pq.read_metadata(p).num_rows == rows_per_chunk(plan, c):
                    done.add(c)
            except Exception:  # noqa: BLE001 - any unreadable file is simply not done
                pass
    return done


def _write_atomic(path: Path, write: Callable[[Path], object]) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    write(tmp)
    os.replace(tmp, path)


def write_text(path: Path, text: str) -> None:
    _write_atomic(path, lambda p: p.write_text(text))


def check_dir(plan: Plan, out: Path) -> bool:
    """True if ``out`` holds this campaign already, False if it holds none; a different
    campaign (or chunks without a manifest) is refused: a changed spec never mixes rows."""
    manifest = out / "campaign.json"
    if manifest.is_file():
        try:
            old = json.loads(manifest.read_text()).get("fingerprint")
        except (OSError, ValueError, AttributeError):
            old = None
        if old != fingerprint(plan):
            raise ParamError(f"{out}: holds another campaign (spec or parameter files changed);"
                             f" use another --out or remove {out}")
        return True
    if (out / "chunks").is_dir() and any((out / "chunks").iterdir()):
        raise ParamError(f"{out}: has chunks but no campaign.json; use another --out or "
                         f"remove {out}")
    return False


def prepare(plan: Plan, out: Path) -> None:
    """Create ``out`` with its manifest (after :func:`check_dir`)."""
    if check_dir(plan, out):
        return
    try:
        (out / "chunks").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ParamError(f"{out}: cannot create: {exc.strerror}") from exc
    obj = {"name": plan.spec.name, "spec": plan.source, "fingerprint": fingerprint(plan),
           "samples": plan.spec.samples, "chunk_size": plan.spec.chunk_size,
           "chunks": plan.n_chunks}
    write_text(out / "campaign.json", json.dumps(obj, indent=1) + "\n")


async def _identity(address: str, timeout_s: float) -> None:
    """Ask the scheduler who it is, within ``timeout_s`` (a peer that accepts the connection
    and never speaks would hold Dask's own handshake forever)."""
    from distributed.core import rpc

    r = rpc(address, timeout=timeout_s)
    try:
        who = await asyncio.wait_for(r.identity(), timeout_s)
    except TimeoutError:
        raise TimeoutError("no reply") from None
    finally:
        await r.close_rpc()
    if who.get("type") != "Scheduler":
        raise ConnectionError(f"a {who.get('type')!r}, not a scheduler")


@contextmanager
def dask_client(workers: int | None, scheduler: str | None,
                timeout_s: float = CONNECT_TIMEOUT_S) -> Iterator[Any]:
    """An embedded LocalCluster (one single-threaded worker process per core, or ``workers``)
    or a client of the scheduler at ``scheduler``; one :class:`ParamError` if it does not
    answer (or has no worker) within ``timeout_s``."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError as exc:
        raise ParamError("smc-sim campaign needs Dask and pyarrow: pip install -e "
                         "\".[campaign]\"") from exc
    if scheduler is not None:
        try:
            asyncio.run(_identity(scheduler, timeout_s))
            client = Client(scheduler, timeout=f"{timeout_s}s")
        except Exception as exc:  # noqa: BLE001 - every connection failure is one line
            msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ParamError(f"--scheduler {scheduler}: no Dask scheduler answered within "
                             f"{timeout_s:g} s ({msg})") from None
        try:
            client.wait_for_workers(1, timeout=timeout_s)
        except Exception:  # noqa: BLE001
            client.close()
            raise ParamError(f"--scheduler {scheduler}: the scheduler has no worker after "
                             f"{timeout_s:g} s") from None
        try:
            yield client
        finally:
            client.close()
        return
    n = workers or os.cpu_count() or 1
    with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR) as cluster, \
            Client(cluster) as client:
        yield client


@dataclass
class RunInfo:
    wall_s: float
    workers: int
    flown_chunks: int
    resumed_chunks: int


class Progress:
    """Samples done, rate and ETA on stderr: a redrawn bar on a terminal, else a line per 10 %."""

    def __init__(self, total: int, quiet: bool = False) -> None:
        self.total, self.quiet = total, quiet
        self.tty = sys.stderr.isatty()
        self.started = time.perf_counter()
        self.next_line = 0.0

    def __call__(self, done: int, new: int) -> None:
        if self.quiet:
            return
        elapsed = time.perf_counter() - self.started
        rate = new / elapsed if elapsed > 0 else 0.0
        eta = (self.total - done) / rate if rate > 0 else math.inf
        frac = done / self.total
        bar = "#" * int(30 * frac)
        line = (f"[campaign] [{bar:<30}] {done}/{self.total} samples, {rate:.1f} samples/s, "
                f"ETA {'?' if not math.isfinite(eta) else f'{eta:.0f} s'}")
        if self.tty:
            print("\r" + line, end="\n" if done >= self.total else "", file=sys.stderr,
                  flush=True)
        elif frac >= self.next_line or done >= self.total:
            print(line, file=sys.stderr, flush=True)
            self.next_line = min(1.0, frac + 0.1)


def run(plan: Plan, out: Path, workers: int | None = None, scheduler: str | None = None,
        quiet: bool = False) -> RunInfo:
    """Fly every chunk not yet in ``out``; write each as it finishes. Nothing is written
    before the spec, the directory and the cluster are known good."""
    import pyarrow.parquet as pq

    started = time.perf_counter()
    done = _done(plan, out) if check_dir(plan, out) else set()
    todo = [c for c in range(plan.n_chunks) if c not in done]
    progress = Progress(plan.spec.samples, quiet)
    n_done = sum(len(plan.chunk(c)) for c in done)
    if done and not quiet:
        print(f"[campaign] resuming: {len(done)} of {plan.n_chunks} chunks already in {out}",
              file=sys.stderr, flush=True)
    n_workers = 0
    if todo:
        from dask.distributed import as_completed

        with dask_client(workers, scheduler, CONNECT_TIMEOUT_S) as client:
            prepare(plan, out)
            n_workers = len(client.scheduler_info()["workers"])
            plan.chunks  # noqa: B018 - the layout computed once, sent with the plan
            remote = client.scatter(plan, broadcast=True)
            order = submission_order(plan, todo)
            futures = {client.submit(run_chunk, remote, c, pure=False,
                                     priority=len(order) - rank): c
                       for rank, c in enumerate(order)}
            new = 0
            progress(n_done, 0)
            for fut in as_completed(futures):
                c = futures[fut]
                table = _table(plan, fut.result())
                _write_atomic(chunk_path(out, c), partial(pq.write_table, table))
                n_done += len(plan.chunk(c))
                new += len(plan.chunk(c))
                progress(n_done, new)
    return RunInfo(time.perf_counter() - started, n_workers, len(todo), len(done))


def read_rows(plan: Plan, out: Path) -> dict[str, Any]:
    """Every row of a finished campaign as numpy columns, by sample (each sample's flights
    in their order in the chunk)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    missing = [c for c in range(plan.n_chunks) if not chunk_path(out, c).is_file()]
    if missing:
        raise ParamError(f"{out}: chunk {missing[0]} missing; run the campaign again to finish")
    table = pa.concat_tables([pq.read_table(chunk_path(out, c)) for c in range(plan.n_chunks)])
    table = table.take(np.argsort(table.column("sample").to_numpy(), kind="stable"))
    return {name: table.column(name).to_numpy(zero_copy_only=False)
            for name in table.column_names}
