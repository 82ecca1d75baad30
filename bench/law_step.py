"""The control law's own CPU per step (``sosmc_hw``, the offboard's default), with no link, SITL
or logging: at a fixed dt and with the irregular dt of a real flight at 250 Hz.

    .venv/bin/python bench/law_step.py [--steps 5000] [--repeat 5] [--rate 250] [--dump FILE]

The law is fed a state that follows a 1 m circle at 0.5 rad/s with small offsets (open loop: the
command is not flown), so that every branch of a tracking flight runs. "varying" steps through
autopilot times drawn (seeded) from the histogram measured on real flights (4 ms x542, 3 ms
x131, 2 ms x129, 8 ms x104, 5-7 ms a few each) in millisecond timestamps, the dt being what
``smc-offboard`` gives the law for them (``_measured_dt``: the nominal period within 5 %, else
the measured one clamped to [0.5, 2] periods). Each figure is the best of ``--repeat`` runs of
``--steps`` steps (us per step), each with a new law (the command filters' cache is the
module's: the first run also pays each distinct dt's matrix exponential, and is printed too);
the machine's other load changes the figures by tens of per cent.
``--dump FILE`` writes every output of both runs as float.hex, for a byte-for-byte comparison
of two versions of the law.
"""

from __future__ import annotations

import argparse
import math
import random
import time
from collections.abc import Iterator
from pathlib import Path

from smc_offboard.control import make_controller
from smc_offboard.core import params
from smc_offboard.core.types import Reference, VehicleState
from smc_offboard.offboard.flight import _measured_dt

#: (autopilot step in ms, count) of real flights at 250 Hz (issue 24, bench/companion_budget.py)
DT_HISTOGRAM_MS = ((4, 542), (3, 131), (2, 129), (8, 104), (5, 30), (6, 20), (7, 10), (1, 10),
                   (12, 5))


def dt_sequence(n: int, period: float, seed: int = 24) -> list[float]:
    """``n`` dt of millisecond autopilot times drawn from :data:`DT_HISTOGRAM_MS`."""
    rng = random.Random(seed)
    steps = [ms for ms, count in DT_HISTOGRAM_MS for _ in range(count)]
    t_ms, last = 1000, 1.0
    out = []
    for _ in range(n):
        t_ms += rng.choice(steps)
        t = t_ms / 1000.0
        out.append(_measured_dt(t - last, period))
        last = t
    return out


def samples(dts: list[float]) -> Iterator[tuple[float, VehicleState, Reference, float]]:
    """(t, state, reference, dt) along a 1 m circle at 0.5 rad/s, 2 m up, the state a little
    off it."""
    t = 0.0
    for k, dt in enumerate(dts):
        t += dt
        c, s = math.cos(0.5 * t), math.sin(0.5 * t)
        ref = Reference((c, s, 2.0), (-0.5 * s, 0.5 * c, 0.0), (-0.25 * c, -0.25 * s, 0.0),
                        0.1 * t, 0.1, 0.0)
        w = 0.01 * math.sin(7.0 * t + 0.3 * k)
        st = VehicleState(t, (c + w, s - w, 2.0 + 0.5 * w), (-0.5 * s + w, 0.5 * c, -w),
                          (0.02 + w, -0.01 - w, 0.1 * t + w), (0.1 * w, -0.2 * w, 0.1 + w))
        yield t, st, ref, dt


def run(dts: list[float], sink: list[str] | None) -> float:
    """Seconds of CPU of the law's update over ``dts`` (a fresh law); its outputs to ``sink``."""
    law = make_controller("sosmc_hw", params.load_gains("sosmc_hw"), params.load_vehicle(),
                          params.load_position_loop())
    data = list(samples(dts))
    t0 = time.process_time()
    if sink is None:
        for t, st, ref, dt in data:
            law.update(t, st, ref, dt)
    else:
        for t, st, ref, dt in data:
            cmd, status = law.update(t, st, ref, dt)
            sink.append(" ".join(x.hex() for x in (cmd.thrust_n, *cmd.torque_flu_nm,
                                                   *status.sigma, *status.attitude_ref_rad,
                                                   *status.body_rate_des_flu_rad_s)))
    return time.process_time() - t0


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=5000)
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--rate", type=float, default=250.0, help="control rate (Hz)")
    p.add_argument("--dump", type=Path, help="write every output as float.hex to this file")
    a = p.parse_args()
    period = 1.0 / a.rate
    cases = {"fixed": [period] * a.steps, "varying": dt_sequence(a.steps, period)}
    lines: list[str] = []
    for name, dts in cases.items():
        changes = sum(1 for x, y in zip(dts, dts[1:]) if x != y)
        times = [run(dts, None) for _ in range(a.repeat)]
        print(f"{name:8s} dt: {1e6 * min(times) / len(dts):7.1f} us/step  ({len(dts)} steps, "
              f"{changes} dt changes, {len(set(dts))} distinct dt, best of {a.repeat}; "
              f"the first run {1e6 * times[0] / len(dts):.1f})")
        if a.dump is not None:
            lines.append(f"# {name}")
            run(dts, lines)
    if a.dump is not None:
        a.dump.write_text("\n".join(lines) + "\n")
        print(f"wrote {a.dump}")


if __name__ == "__main__":
    main()
