"""Lockstep closed loop over MAVLink: real-time factor at a control rate, and the control law's
time per call.

    .venv/bin/python bench/loopback_speed.py [--rate 1000] [--seconds 10] [--scenario s1]

Flies ``smc-offboard --sitl`` (lockstep, spawned at the scenario's initial state, no landing)
in this process against the SITL child, both over ``mavutil`` UDP connections on 127.0.0.1,
and prints simulated seconds / wall seconds; then times ``SlidingModeController.update`` alone.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import statistics
import tempfile
import time
from pathlib import Path

import yaml

from smc_offboard.cli.offboard import main as offboard_main
from smc_offboard.control import make_controller
from smc_offboard.core import params
from smc_offboard.model.dynamics import to_vehicle_state
from smc_offboard.sim.loop import initial_state
from smc_offboard.sim.trajectories import make_trajectory


def realtime_factor(scenario: str, seconds: float, rate: float, controller: str) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        d = yaml.safe_load(params.scenario_path(scenario).read_text())
        d["duration_s"] = seconds
        sc = Path(tmp) / "bench.yaml"
        sc.write_text(yaml.safe_dump(d))
        t0 = time.perf_counter()
        with contextlib.redirect_stdout(io.StringIO()):
            rc = offboard_main(["--sitl", "--spawn", "scenario", "--no-land", "--quiet",
                                "--no-figures", "--rate", f"{rate:g}", "--scenario", str(sc),
                                "--controller", controller, "--out", tmp])
        wall = time.perf_counter() - t0
    if rc != 0:
        raise SystemExit(f"flight failed with exit code {rc}")
    return seconds / wall


def law_times_us(scenario: str, controller: str, n: int) -> list[float]:
    sc = params.load_scenario(scenario)
    ctrl = make_controller(controller, params.load_gains(controller), params.load_vehicle(),
                           params.load_position_loop())
    traj = make_trajectory(sc.trajectory)
    x = initial_state(sc)
    out = []
    for k in range(n):
        t = k * 1e-3
        s, r = to_vehicle_state(t, x), traj(t)
        t0 = time.perf_counter_ns()
        ctrl.update(t, s, r, 1e-3)
        out.append((time.perf_counter_ns() - t0) / 1e3)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="s1")
    ap.add_argument("--controller", default="sosmc")
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated seconds flown")
    a = ap.parse_args()
    rtf = realtime_factor(a.scenario, a.seconds, a.rate, a.controller)
    print(f"lockstep loopback at {a.rate:g} Hz ({a.scenario}, {a.controller}): real-time factor "
          f"{rtf:.2f} (target >= 3)")
    times = sorted(law_times_us(a.scenario, a.controller, 20000))
    print(f"control law per call: median {statistics.median(times):.1f} us, "
          f"p99 {times[int(0.99 * len(times))]:.1f} us (target median <= 50 us)")


if __name__ == "__main__":
    main()
