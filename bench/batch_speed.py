"""Vehicle-steps per second of the batch engine against the scalar simulator, in one run.

    .venv/bin/python bench/batch_speed.py [--samples 4000] [--seconds 1] [--scenario s3]
                                          [--controller sosmc] [--actuator motors]

Samples as in ``params/campaigns/paper.yaml``: mass and inertia +-20 %, disturbance amplitude
+-50 % (and the rest of the vehicle as shipped). Two batches: every sample at 1 kHz, and control
rates drawn from the divisors of the plant rate in 50-1000 Hz; then the first again on two
threads (one process: numpy releases the GIL in its loops), and both in two worker processes
with ``--samples`` each (both cores, each with a chunk of its own as the campaign's two Dask
workers run theirs: ``params/campaigns/paper.yaml`` has 2,500 samples, 7,500 flights, per
chunk; the goal's figure). The scalar figures are :func:`smc_offboard.batch.run_scalar` on
a few of the same samples (``sim.simulate`` with its history) and ``sim.simulate`` as
``bench/sim_speed.py`` runs it.
Wall time and CPU time (this process's; the workers' own for the two processes) are both
printed, with the load average: the machine is shared. Whether ``atan2`` runs compiled (numba,
the ``campaign`` extra) is printed first; its compilation is done before the timings. Then
``sosmc_hw`` at 250 Hz on s3 (ideal actuator) in the two worker processes, under ideal
conditions and under ``field`` (estimate, world and links; each sample its own seed).
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from smc_offboard.batch import SimSetup, arrays, run_batch, run_scalar
from smc_offboard.conditions import IDEAL, Conditions, load_conditions
from smc_offboard.core import params
from smc_offboard.sim.loop import simulate

GOAL = 2_000_000
#: sosmc_hw's under the field conditions (issue 23).
HW_GOAL = 1_000_000


def samples(n: int, rates: Sequence[int], a: argparse.Namespace, seed: int,
            conditions: Conditions = IDEAL) -> list[SimSetup]:
    rng = np.random.default_rng(seed)
    v, loop = params.load_vehicle(), params.load_position_loop()
    sc = dc.replace(params.load_scenario(a.scenario), duration_s=a.seconds)
    gains = params.load_gains(a.controller)
    out = []
    for j in range(n):
        m, i = rng.uniform(0.8, 1.2, 2)
        vehicle = dc.replace(v, mass_kg=v.mass_kg * m, ixx_kg_m2=v.ixx_kg_m2 * i,
                             iyy_kg_m2=v.iyy_kg_m2 * i, izz_kg_m2=v.izz_kg_m2 * i)
        dist = tuple(dc.replace(d, amplitude=d.amplitude * rng.uniform(0.5, 1.5))
                     for d in sc.disturbances)
        dec = int(round(1.0 / (sc.ts_s * rates[int(rng.integers(len(rates)))])))
        out.append(SimSetup(dc.replace(sc, disturbances=dist), a.controller, gains, vehicle,
                            loop, a.actuator, dec, conditions=conditions,
                            seed=None if conditions is IDEAL else seed * n + j))
    return out


def timed(fn: Callable[[], object]) -> tuple[float, float]:
    w, c = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - w, time.process_time() - c


def _cpu_of_batch(setups: list[SimSetup]) -> float:
    """run_batch in a worker process: its CPU seconds."""
    c = time.process_time()
    run_batch(setups)
    return time.process_time() - c


def hardware_figure(a: argparse.Namespace, pool: ProcessPoolExecutor) -> None:
    """``sosmc_hw`` at 250 Hz on s3, ideal actuator, in the two workers, under ideal conditions
    and under ``field``: the figure issue 23 follows (:data:`HW_GOAL` under field)."""
    hw = argparse.Namespace(**{**vars(a), "controller": "sosmc_hw", "actuator": "ideal",
                               "scenario": "s3"})
    list(pool.map(_cpu_of_batch, [samples(2, [250], hw, 1)] * 2))  # the law's first use
    for name, cond in (("ideal", IDEAL), ("field", load_conditions("field"))):
        chunks = [samples(a.samples, [250], hw, seed, cond) for seed in (2, 3)]
        w0 = time.perf_counter()
        cpus = list(pool.map(_cpu_of_batch, chunks))
        wall = time.perf_counter() - w0
        steps = sum(s.steps for c in chunks for s in c)
        print(f"sosmc_hw under {name}, 250 Hz, s3, 2 worker processes: batch "
              f"{steps / wall:,.0f} vehicle-steps/s wall (target {HW_GOAL:,} under field; "
              f"{steps / sum(cpus):,.0f} per CPU second of the two)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=4000)
    ap.add_argument("--seconds", type=float, default=1.0, help="simulated seconds per sample")
    ap.add_argument("--scenario", default="s3")
    ap.add_argument("--controller", default="sosmc")
    ap.add_argument("--actuator", default="motors")
    ap.add_argument("--scalar-samples", type=int, default=3)
    a = ap.parse_args()
    plant_hz = round(1.0 / params.load_scenario(a.scenario).ts_s)
    mixed = [r for r in range(50, 1001) if plant_hz % r == 0]
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; {a.samples} samples "
          f"of {a.scenario} {a.controller} {a.actuator}, {a.seconds:g} s each; atan2 "
          f"{'compiled by numba' if arrays.compiled_atan2() else 'mapped (numba not installed)'}")
    run_batch(samples(2, [1000], a, 1))  # imports and numba's compilation out of the timings
    for label, rates, threads in (("1 kHz", [1000], 1), (f"rates {mixed}", mixed, 1),
                                  ("1 kHz, 2 threads", [1000], 2)):
        setups = samples(a.samples, rates, a, 1)
        steps = sum(s.steps for s in setups)
        wall, cpu = timed(lambda setups=setups, threads=threads: run_batch(setups, threads))
        few = setups[:a.scalar_samples]
        s_wall, s_cpu = timed(lambda few=few: [run_scalar(s) for s in few])
        s_steps = sum(s.steps for s in few)
        gain = (steps / wall) / (s_steps / s_wall)
        print(f"{label}: batch {steps / wall:,.0f} vehicle-steps/s wall ({steps / cpu:,.0f} per "
              f"CPU second; goal {GOAL:,} on 2 cores, i.e. {GOAL // 2:,} per CPU second with "
              f"a worker per core); scalar run_scalar {s_steps / s_wall:,.0f} steps/s wall "
              f"({s_steps / s_cpu:,.0f} per CPU second): x{gain:.0f}")
    with ProcessPoolExecutor(2) as pool:
        list(pool.map(_cpu_of_batch, [samples(2, [1000], a, 1)] * 2))  # started, compiled
        for label, rates in (("1 kHz", [1000]), (f"rates {mixed}", mixed)):
            chunks = [samples(a.samples, rates, a, seed) for seed in (2, 3)]
            w0 = time.perf_counter()
            cpus = list(pool.map(_cpu_of_batch, chunks))
            wall = time.perf_counter() - w0
            steps = sum(s.steps for c in chunks for s in c)
            print(f"{label}, 2 processes: batch {steps / wall:,.0f} vehicle-steps/s wall (goal "
                  f"{GOAL:,}; {steps / sum(cpus):,.0f} per CPU second of the two)")
        hardware_figure(a, pool)
    v, loop = params.load_vehicle(), params.load_position_loop()
    sc = dc.replace(params.load_scenario("s3"), duration_s=10.0)
    gains = params.load_gains("sosmc")
    best = 0.0
    for _ in range(3):
        r = simulate(sc, "sosmc", gains, v, loop, "ideal")
        best = max(best, round(sc.duration_s / sc.ts_s) / r.wall_s)
    print(f"sim.simulate (s3, sosmc, ideal, recording, as bench/sim_speed.py): {best:,.0f} "
          f"steps/s (goal 50,000)")
    print(f"load average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
