"""Steps per second of ``smc-sim`` under realistic conditions, compiled and in the Python loop,
for ``sosmc_hw`` (issue 23: compiled scalar ``sosmc_hw`` under ``field`` >= 100,000 steps/s),
``px4_cascade`` or a paper law (``--euler-rates``: differentiated, as ``smc-sim bench`` flies
them, or rebuilt).

    .venv/bin/python bench/sim_hw_speed.py [--controller sosmc_hw] [--scenario s3]
                                           [--conditions field] [--rate 250] [--actuator motors]
                                           [--euler-rates measured] [--seconds 20] [--repeat 3]

What ``smc-sim --scenario s3 --controller sosmc_hw --actuator motors --rate 250 --conditions
field`` runs: the whole ``simulate`` call (conditions built, draws taken, trajectory and
disturbance tabled, the loop, the history recorded), per wall second and per CPU second of this
process, best of ``--repeat``; the compiled loop after the time to compile it or load it from
its cache. The time of day and the load average are printed beside the figures (the host's
speed varies by the hour: run ``bench/law_step.py`` beside it).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

from loop_timing import loop_rates

from smc_offboard.conditions import load_conditions
from smc_offboard.control import CONTROLLERS
from smc_offboard.core import params
from smc_offboard.sim.loop import EULER_RATE_SOURCES, decimation_for, simulate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", choices=CONTROLLERS, default="sosmc_hw")
    ap.add_argument("--scenario", default="s3")
    ap.add_argument("--conditions", default="field")
    ap.add_argument("--rate", type=float, default=250.0, help="control rate (Hz)")
    ap.add_argument("--actuator", choices=("ideal", "motors"), default="motors")
    ap.add_argument("--euler-rates", choices=EULER_RATE_SOURCES, default="measured")
    ap.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per run")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    vehicle, loop = params.load_vehicle(), params.load_position_loop()
    gains = params.load_gains(a.controller)
    cond = load_conditions(a.conditions)
    sc = dataclasses.replace(params.load_scenario(a.scenario), duration_s=a.seconds)
    dec = decimation_for(sc, a.rate)
    steps = round(sc.duration_s / sc.ts_s) + 1

    print(f"{time.strftime('%H:%M:%S', time.gmtime())} UTC, load average "
          f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    def run(compiled: bool, warm_up: bool) -> None:
        flown = dataclasses.replace(sc, duration_s=sc.ts_s) if warm_up else sc
        simulate(flown, a.controller, gains, vehicle, loop, a.actuator, dec, conditions=cond,
                 euler_rates=a.euler_rates, compiled=compiled)

    for what, compiled, best, best_cpu in loop_rates(run, steps, a.repeat):
        goal = "; goal >= 100,000" if compiled and a.controller == "sosmc_hw" else ""
        print(f"smc-sim {what} ({sc.name} {a.seconds:g} s, {a.controller}, {a.actuator}, "
              f"{a.rate:g} Hz, {a.conditions}, Euler rates {a.euler_rates}, recording): "
              f"{best:,.0f} steps/s "
              f"({best_cpu:,.0f} per CPU second{goal})")


if __name__ == "__main__":
    main()
