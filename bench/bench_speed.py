"""How long ``smc-sim bench`` takes for the issue's grid: 3 scenarios x 5 controllers x
4 conditions x 3 seeds (the ideal condition runs once), 250 Hz, motors. Prints figures; not a test.

    .venv/bin/python bench/bench_speed.py [--workers N] [--seeds 3]
"""

from __future__ import annotations

import argparse
import os
import time

from smc_offboard.control import CONTROLLERS
from smc_offboard.core import params
from smc_offboard.sim import bench


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=os.cpu_count())
    ap.add_argument("--seeds", type=int, default=3)
    a = ap.parse_args()
    spec = bench.BenchSpec(("s1", "s2", "s3"), CONTROLLERS, ("ideal", "px4-ekf", "windy", "field"),
                           a.seeds)
    started = time.perf_counter()
    records = bench.run(spec, a.workers)
    wall = time.perf_counter() - started
    steps = sum(round(params.load_scenario(r["scenario"]).duration_s
                      / params.load_scenario(r["scenario"]).ts_s) for r in records)
    print(f"grid: {len(spec.scenarios)} scenarios x {len(spec.controllers)} controllers x "
          f"{len(spec.conditions)} conditions, {a.seeds} seeds per noisy condition = "
          f"{len(records)} runs, {a.workers} workers")
    print(f"wall {wall:.1f} s (target < 600 s); {len(records) / wall:.2f} runs/s; "
          f"{steps / wall:,.0f} plant steps/s over all workers")
    print(f"diverged runs: {sum(1 for r in records if r['failed'])}")


if __name__ == "__main__":
    main()
