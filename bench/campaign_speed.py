"""What a campaign costs: one chunk of a spec through run_batch against the same flights
through run_scalar, in CPU seconds per vehicle-step, and the whole campaign extrapolated.

    .venv/bin/python bench/campaign_speed.py [--spec params/campaigns/paper.yaml]
                                             [--samples 300] [--chunk 0] [--scalar 6]
                                             [--seconds 4]

The first ``--samples`` samples of chunk ``--chunk`` of the spec (as the campaign lays them
out: alike in scenario and control rate, ``campaign.spec.CHUNK_LAYOUT``; every flight of each:
scenario x controllers x conditions) are flown as one run_batch call, their first ``--scalar``
flights through run_scalar; ``--seconds`` caps each flight's duration (the cost per step does
not depend on it). CPU time of this process is the measure (the machine is shared; the load is
printed); the campaign's wall time on W idle cores is its CPU time / W. A flight that diverges is
counted by the steps it flew (the batch engine flies ended flights on until they are an eighth
of their group, then drops them; that CPU time is counted too).
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import os
import time

from smc_offboard.batch import SimSetup, run_batch, run_scalar
from smc_offboard.campaign.spec import CAMPAIGNS_DIR, load_plan, scenario_of, setups


def _capped(s: SimSetup, seconds: float) -> SimSetup:
    return dc.replace(s, scenario=dc.replace(s.scenario,
                                             duration_s=min(seconds, s.scenario.duration_s)))


def _timed(fn, *args):  # type: ignore[no-untyped-def]
    w0, c0 = time.perf_counter(), time.process_time()
    out = fn(*args)
    return out, time.perf_counter() - w0, time.process_time() - c0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default=str(CAMPAIGNS_DIR / "paper.yaml"))
    ap.add_argument("--samples", type=int, default=300)
    ap.add_argument("--chunk", type=int, default=0)
    ap.add_argument("--scalar", type=int, default=6)
    ap.add_argument("--seconds", type=float, default=4.0)
    a = ap.parse_args()
    plan = load_plan(a.spec)
    chosen = plan.chunk(a.chunk)[:a.samples]
    full = [f.setup for i in chosen for f in setups(plan, i)]
    flights = [_capped(s, a.seconds) for s in full]
    grid = [s.steps for s in flights]
    out, wall, cpu = _timed(run_batch, flights)
    computed = sum(grid)
    scalar_out, swall, scpu = _timed(lambda fs: [run_scalar(s) for s in fs],
                                     flights[:a.scalar])
    scomputed = sum(grid[:a.scalar])
    per_sample = len(plan.spec.controllers) * len(plan.spec.conditions)
    n_flights = plan.spec.samples * per_sample
    total = per_sample * sum(round(scenario_of(plan, i).duration_s / scenario_of(plan, i).ts_s)
                             for i in range(plan.spec.samples))  # whole flights
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; spec "
          f"{plan.spec.name}: {n_flights:,} flights, {total:.3g} plant steps in all; chunk "
          f"{a.chunk}: {len(chosen)} samples, {len({s.scenario.name for s in full})} scenarios, "
          f"{len({(s.controller, s.decimation) for s in full})} (controller, rate) pairs")
    print(f"run_batch : {len(flights)} flights x <= {a.seconds:g} s, {computed:,} steps in "
          f"{wall:.1f} s wall / {cpu:.1f} s CPU -> {computed / cpu:,.0f} steps per CPU-s "
          f"({sum(not o.bounded for o in out)} unbounded)")
    print(f"run_scalar: {a.scalar} flights, {scomputed:,} steps in {swall:.1f} s wall / "
          f"{scpu:.1f} s CPU -> {scomputed / scpu:,.0f} steps per CPU-s "
          f"({sum(not o.bounded for o in scalar_out)} unbounded)")
    for name, rate in (("run_batch", computed / cpu), ("run_scalar", scomputed / scpu)):
        cpu_s = total / rate
        print(f"whole campaign with {name}: {cpu_s:,.0f} CPU-s = {cpu_s / 60 / 2:,.1f} min on "
              f"2 idle cores, {cpu_s / 60 / 16:,.1f} min on 16")


if __name__ == "__main__":
    main()
