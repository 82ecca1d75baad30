"""How long ``smc-sim bench``'s default grid takes: 3 scenarios x 5 controllers x the five
default conditions x 3 seeds (the ideal condition runs once) = 195 runs, 250 Hz, motors; through
``simulate`` (``sim.bench.run``, what ``smc-sim bench`` runs) and through the batch engine
(``batch.bench_runs.run``), and the largest difference between their records per metric.
Prints figures; not a test.

    .venv/bin/python bench/bench_speed.py [--workers N] [--seeds 3] [--path both|scalar|batch]
"""

from __future__ import annotations

import argparse
import math
import os
import time
from collections.abc import Callable, Sequence
from typing import Any

from smc_offboard.batch import bench_runs
from smc_offboard.control import CONTROLLERS
from smc_offboard.core import params
from smc_offboard.sim import bench

Runner = Callable[[bench.BenchSpec, int], list[dict[str, Any]]]


def leaves(v: Any, path: str = "") -> dict[str, Any]:
    if isinstance(v, dict):
        return {k: x for key, item in v.items() for k, x in leaves(item, f"{path}.{key}").items()}
    return {path: v}


def largest_differences(a: Sequence[dict[str, Any]], b: Sequence[dict[str, Any]]) -> (
        dict[str, float]):
    """max |a - b| per metric over the runs (numbers; lists elementwise; other leaves 0 when
    equal, inf when not); ``wall_s`` and the PSD arrays' own values are left to the metrics
    they make (``power_above_20hz``)."""
    out: dict[str, float] = {}
    for ra, rb in zip(a, b, strict=True):
        fa, fb = leaves(ra.get("metrics") or {}), leaves(rb.get("metrics") or {})
        for k in fa.keys() | fb.keys():
            x, y = fa.get(k), fb.get(k)
            if k.endswith("wall_s"):
                continue
            if isinstance(x, float) and isinstance(y, float):
                d = 0.0 if x == y else abs(x - y)
            else:
                d = 0.0 if x == y else math.inf
            out[k] = max(out.get(k, 0.0), d)
        out["failed"] = max(out.get("failed", 0.0), 0.0 if ra["failed"] == rb["failed"]
                            else math.inf)
    return out


def timed(name: str, runner: Runner, spec: bench.BenchSpec, workers: int) -> list[
        dict[str, Any]]:
    started = time.perf_counter()
    cpu = time.process_time()
    records = runner(spec, workers)
    wall = time.perf_counter() - started
    steps = sum(round(params.load_scenario(r["scenario"]).duration_s
                      / params.load_scenario(r["scenario"]).ts_s) for r in records)
    print(f"{name}: {len(records)} runs, {workers} workers: wall {wall:.1f} s (issue 23: "
          f"< 60 s); {steps / wall:,.0f} plant steps/s over all workers; diverged "
          f"{sum(1 for r in records if r['failed'])} (this process's CPU "
          f"{time.process_time() - cpu:.1f} s)", flush=True)
    return records


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=os.cpu_count())
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--path", choices=("both", "scalar", "batch"), default="both")
    a = ap.parse_args()
    spec = bench.BenchSpec(("s1", "s2", "s3"), CONTROLLERS, bench.DEFAULT_CONDITIONS, a.seeds)
    runs = {}
    if a.path in ("both", "scalar"):
        runs["scalar"] = timed("simulate (sim.bench.run)", bench.run, spec, a.workers)
    if a.path in ("both", "batch"):
        runs["batch"] = timed("batch engine (batch.bench_runs.run)", bench_runs.run, spec,
                              a.workers)
    if len(runs) == 2:
        print("max |simulate - batch| per metric over the runs:")
        for k, v in sorted(largest_differences(runs["scalar"], runs["batch"]).items()):
            print(f"  {k.lstrip('.'):32s} {v:.3g}")


if __name__ == "__main__":
    main()
