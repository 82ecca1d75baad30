"""The timing both ``smc-sim`` loop benchmarks share (``sim_speed.py``, ``sim_hw_speed.py``):
the compiled loop when numba is there (after the time to compile it or load it from its cache)
and the Python loop, each the best of ``repeat`` whole runs, per wall and per CPU second."""

from __future__ import annotations

import time
from collections.abc import Callable

from smc_offboard.sim import compiled as sim_compiled


def loop_rates(run: Callable[[bool, bool], None], steps: int,
               repeat: int) -> list[tuple[str, bool, float, float]]:
    """``run(compiled, warm_up)`` flies one run (``warm_up``: a one-step run that compiles);
    (what, compiled, best steps per wall second, best per CPU second) for each loop."""
    loops = [(False, "Python loop")]
    if sim_compiled.available():
        c0 = time.perf_counter()
        run(True, True)
        print(f"compiled loop ready in {time.perf_counter() - c0:.2f} s (numba: compiled, or "
              "loaded from its cache)")
        loops.insert(0, (True, "compiled loop"))
    else:
        print("compiled loop: numba is not installed (pip install -e '.[campaign]')")
    rates = []
    for compiled, what in loops:
        best = best_cpu = 0.0
        for _ in range(repeat):
            c0, w0 = time.process_time(), time.perf_counter()
            run(compiled, False)
            best = max(best, steps / (time.perf_counter() - w0))
            best_cpu = max(best_cpu, steps / (time.process_time() - c0))
        rates.append((what, compiled, best, best_cpu))
    return rates
