"""Simulated steps per second of plant (RK4) + SOSMC at Ts = 1 ms, in one process.

    .venv/bin/python bench/sim_speed.py [--scenario s3] [--controller sosmc] [--seconds 10]
                                        [--actuator ideal]

Prints the figure for the closed loop as `smc-sim` runs it (trajectory, controller, ideal
actuator, RK4 plant, history recording, the whole `simulate` call; goal >= 50,000): compiled
by numba when it is installed (after the time to compile it or load it from its cache), and
the Python loop; then the bare Python plant + controller step. Each per wall second and per
CPU second of this process (the machine may be shared).
``bench/batch_speed.py`` compares the batch engine with this loop.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

from loop_timing import loop_rates

from smc_offboard.control import make_controller
from smc_offboard.core import params
from smc_offboard.model.dynamics import PlantConstants, PlantInput, derivatives, to_vehicle_state
from smc_offboard.model.integrator import rk4_step
from smc_offboard.sim.loop import initial_state, simulate
from smc_offboard.sim.trajectories import make_trajectory


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="s3")
    ap.add_argument("--controller", default="sosmc")
    ap.add_argument("--actuator", choices=("ideal", "motors"), default="ideal")
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per run")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    vehicle, loop = params.load_vehicle(), params.load_position_loop()
    gains = params.load_gains(a.controller)
    sc = dataclasses.replace(params.load_scenario(a.scenario), duration_s=a.seconds)
    steps = round(sc.duration_s / sc.ts_s)

    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    def run(compiled: bool, warm_up: bool) -> None:
        flown = dataclasses.replace(sc, duration_s=sc.ts_s) if warm_up else sc
        simulate(flown, a.controller, gains, vehicle, loop, a.actuator, compiled=compiled)

    for what, _, best, best_cpu in loop_rates(run, steps, a.repeat):
        print(f"smc-sim {what} ({sc.name}, {a.controller}, {a.actuator}, recording): "
              f"{best:,.0f} steps/s ({best_cpu:,.0f} per CPU second; goal >= 50,000)")

    consts = PlantConstants.of(vehicle)
    ctrl = make_controller(a.controller, gains, vehicle, loop)
    traj = make_trajectory(sc.trajectory)
    best = best_cpu = 0.0
    for _ in range(a.repeat):
        ctrl.reset()
        x = initial_state(sc)
        c0 = time.process_time()
        t0 = time.perf_counter()
        for k in range(steps):
            t = k * sc.ts_s
            cmd, _ = ctrl.update(t, to_vehicle_state(t, x), traj(t), sc.ts_s)
            u = PlantInput(cmd.thrust_n, *cmd.torque_flu_nm)
            x = rk4_step(lambda tt, xs, u=u: derivatives(xs, u, consts), t, x, sc.ts_s)
        best = max(best, steps / (time.perf_counter() - t0))
        best_cpu = max(best_cpu, steps / (time.process_time() - c0))
    print(f"bare plant (RK4) + {a.controller} step: {best:,.0f} steps/s ({best_cpu:,.0f} per "
          f"CPU second)")


if __name__ == "__main__":
    main()
