"""``smc-sim tune``: the subcommand's flags and its run (:mod:`smc_offboard.tune`)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from smc_offboard.core import params
from smc_offboard.tune.config import Limits, TuneConfig

if TYPE_CHECKING:
    from smc_offboard.tune.run import Generation


def _list(text: str) -> tuple[str, ...]:
    return tuple(p for p in text.replace(",", " ").split() if p)


def add_parser(sub: Any, epilog: str) -> None:
    d = TuneConfig(vehicle="", out=Path())
    t = sub.add_parser(
        "tune", help="tune sosmc_hw's gains for a vehicle (CMA-ES, batch engine)",
        description="Optimise sosmc_hw's gains for a vehicle with CMA-ES on a robust objective "
                    "(mean + 2 std over Monte Carlo draws of the max-axis RMSE; saturation and "
                    "thrust-variation constraints), each generation one batch on Dask workers. "
                    "Writes DIR/gains/sosmc_hw.yaml, tune.md (before/after on held-out draws), "
                    "tune.json and convergence.png.", epilog=epilog)
    t.add_argument("--vehicle", required=True, metavar="V.yaml",
                   help="vehicle file (or a params/vehicles name)")
    t.add_argument("--conditions", default=d.conditions, metavar="C.yaml",
                   help="condition file or name (default: %(default)s)")
    t.add_argument("--scenarios", type=_list, default=d.scenarios,
                   help="comma-separated (default: s1,s2,s3)")
    t.add_argument("--budget", type=int, default=d.budget, metavar="N",
                   help="candidate gain sets evaluated (default: %(default)s)")
    t.add_argument("--out", type=Path, required=True, help="output directory")
    t.add_argument("--popsize", type=int, default=d.popsize,
                   help="CMA-ES population (default: %(default)s)")
    t.add_argument("--draws", type=int, default=d.draws,
                   help="Monte Carlo draws per generation (default: %(default)s)")
    t.add_argument("--holdout-draws", type=int, default=d.holdout_draws,
                   help="held-out draws of the before/after table (default: %(default)s)")
    t.add_argument("--seed", type=int, default=d.seed, help="tuning seed (default: %(default)s)")
    t.add_argument("--rate", type=float, default=d.rate_hz, metavar="HZ",
                   help="control rate the gains fly at (default: %(default)g)")
    t.add_argument("--tune-duration", type=float, default=d.tune_duration_s, metavar="S",
                   help="flights cut to this long while tuning, 0: whole (the held-out table "
                        "flies them whole; default: %(default)g)")
    t.add_argument("--holdout-duration", type=float, default=d.holdout_duration_s,
                   metavar="S", help="held-out flights cut to this long, 0: whole (default: "
                                     "%(default)g)")
    t.add_argument("--sigma0", type=float, default=d.sigma0,
                   help="initial CMA step, in units of ln(5) (default: %(default)g)")
    t.add_argument("--start", type=Path, default=None, metavar="GAINS.yaml",
                   help="starting sosmc_hw gains (default: the parameter directory's)")
    t.add_argument("--workers", type=int, default=d.workers,
                   help="Dask LocalCluster worker processes; 0: in this process (default: "
                        "%(default)s)")
    t.add_argument("--scheduler", default=None, metavar="tcp://HOST:8786",
                   help="an existing Dask scheduler instead")
    t.add_argument("--saturation-max", type=float, default=Limits.saturation_max,
                   help="constraint: share of commands the mixer changes (default: %(default)g)")
    t.add_argument("--thrust-tv-max", type=float, default=Limits.thrust_tv_max_1_s,
                   help="constraint: thrust total variation / (m g) per second (default: "
                        "%(default)g)")
    t.add_argument("--params", type=Path, default=params.PARAMS_DIR, metavar="DIR",
                   help="parameter directory (default: %(default)s)")
    t.add_argument("--no-figures", action="store_true", help="skip convergence.png")
    t.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    t.add_argument("--json", action="store_true", help="print tune.json's holdout last")


class _Bar:
    """Generations done, best and start objectives, ETA: redrawn on a terminal, else a line
    per generation."""

    def __init__(self, quiet: bool) -> None:
        self.quiet, self.tty = quiet, sys.stderr.isatty()
        self.t0 = time.perf_counter()

    def __call__(self, done: int, total: int, g: Generation | None) -> None:
        if self.quiet:
            return
        el = time.perf_counter() - self.t0
        eta = f"{el / done * (total - done):.0f} s" if done else "?"
        bar = "#" * int(30 * done / max(total, 1))
        tail = "" if g is None else (f", best {1000 * g.best:.0f} mm, CMA mean "
                                     f"{1000 * g.mean_candidate:.0f}, start {1000 * g.start:.0f}")
        line = f"[tune] [{bar:<30}] generation {done}/{total}{tail}, {el:.0f} s, ETA {eta}"
        if self.tty:
            print("\r" + line, end="\n" if done >= total else "", file=sys.stderr, flush=True)
        else:
            print(line, file=sys.stderr, flush=True)

    def stage(self, text: str) -> None:
        if not self.quiet:
            print(f"[tune] {text}", file=sys.stderr, flush=True)


def config(args: argparse.Namespace) -> TuneConfig:
    if not args.saturation_max > 0 or not args.thrust_tv_max > 0:
        raise params.ParamError("--saturation-max and --thrust-tv-max must be > 0")
    return TuneConfig(args.vehicle, args.out, args.conditions, args.scenarios, args.budget,
                      args.popsize, args.draws, args.holdout_draws, args.seed, args.rate,
                      args.tune_duration, args.holdout_duration, args.sigma0, args.workers,
                      args.scheduler, args.params, args.start,
                      Limits(args.saturation_max, args.thrust_tv_max))


def cmd_tune(args: argparse.Namespace) -> int:
    import json

    from smc_offboard.tune import report
    from smc_offboard.tune.run import tune

    cfg = config(args)
    bar = _Bar(args.quiet)
    res = tune(cfg, bar, bar.stage)
    report.write(res, args.out, not args.no_figures)
    h = res.holdout
    print(f"tune: {cfg.vehicle}: robust objective {1000 * h['objective_before']:.1f} -> "
          f"{1000 * h['objective_after']:.1f} mm on {cfg.holdout_draws} held-out draws "
          f"({100 * (h['objective_after'] / h['objective_before'] - 1):+.1f} %) in "
          f"{res.wall_s:.0f} s; wrote {args.out}", file=sys.stderr)
    if args.json:
        print(json.dumps(h))
    return 0
