"""``smc-sim``: the paper's simulation study in one process, without MAVLink.

    smc-sim --scenario s1 --controller sosmc --out DIR [--actuator ideal|motors] [--json]
    smc-sim compare --scenario s3 --out DIR        # several controllers, overlaid
    smc-sim table --out DIR                        # s1-s3 x the paper's controllers, Markdown
    smc-sim bench --out DIR                        # scenarios x controllers x conditions x seeds
    smc-sim campaign SPEC.yaml --out DIR           # Monte Carlo robustness campaign on Dask
    smc-sim tune --vehicle V.yaml --out DIR        # sosmc_hw's gains for a vehicle (CMA-ES)

Exit codes: 0 done, 1 a run diverged, 2 usage or a bad parameter file, 130 interrupted.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

from smc_offboard.analysis.metrics import compute_metrics
from smc_offboard.analysis.plots import bench_figures, comparison_figures, run_figures
from smc_offboard.analysis.report import metrics_table
from smc_offboard.cli import sim_tune
from smc_offboard.conditions import known_conditions, load_conditions
from smc_offboard.control import CONTROLLERS, PAPER_CONTROLLERS
from smc_offboard.core import params
from smc_offboard.core.history import save_npz
from smc_offboard.sim import bench
from smc_offboard.sim.loop import (
    EULER_RATE_SOURCES,
    SimResult,
    SimulationDiverged,
    decimation_for,
    simulate,
)

SUBCOMMANDS = ("run", "compare", "table", "bench", "campaign", "tune")
EPILOG = "exit codes: 0 done, 1 a run diverged, 2 usage or bad parameter file, 130 interrupted"


def package_version() -> str:
    try:
        return version("smc-offboard")
    except PackageNotFoundError:  # a source tree that was not installed
        return "unknown"


def _list(text: str) -> list[str]:
    """``a,b c`` -> [a, b, c]: lists as the issue writes them (comma) or space-separated."""
    return [p for p in text.replace(",", " ").split() if p]


def _flight_path(p: argparse.ArgumentParser, actuator: str, euler_rates: str,
                 rate: float | None) -> None:
    p.add_argument("--actuator", choices=("ideal", "motors"), default=actuator,
                   help="ideal: (T, tau) applied unsaturated, the paper's setting; motors: "
                        "mixer with 0 <= Omega^2 <= Omega_max^2 and motor lag "
                        "(default: %(default)s)")
    p.add_argument("--rate", type=float, default=rate, metavar="HZ",
                   help="control rate, a divisor of the plant rate 1/Ts (default: "
                        + ("1/Ts of the scenario, 1 kHz" if rate is None else "%(default)g Hz")
                        + ")")
    p.add_argument("--euler-rates", choices=EULER_RATE_SOURCES, default=euler_rates,
                   help="measured: the plant's true Euler rates (a disturbance on (23)-(24) "
                        "included; under noisy conditions the estimate's); differentiated: a "
                        "backward difference of the attitude at the control rate, as "
                        "smc-offboard does; rebuilt: W omega from the body rates "
                        "(default: %(default)s)")


def _python_loop(p: argparse.ArgumentParser) -> None:
    p.add_argument("--python-loop", action="store_true",
                   help="run the simulator's Python loop where the numba-compiled one would "
                        "run (the same history bit for bit; for a law edited with what numba "
                        "does not compile, or to step through it)")


def _common(p: argparse.ArgumentParser, vehicle: bool = True) -> None:
    p.add_argument("--out", type=Path, required=True, help="output directory")
    p.add_argument("--params", type=Path, default=params.PARAMS_DIR, metavar="DIR",
                   help="parameter directory (default: %(default)s)")
    if vehicle:  # a campaign names its vehicle in its spec
        p.add_argument("--vehicle", metavar="NAME|FILE",
                       help="the vehicle flown and modelled: params/vehicles/NAME.yaml (e.g. "
                            "px4-sihsim-quadx, ardupilot-quad) or a .yaml file (default: the "
                            "parameter directory's vehicle.yaml, the paper's Pelican)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--quiet", action="store_true", help="no progress line on stderr")


def _conditions_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--conditions", default="ideal", metavar="NAME",
                   help="realistic conditions, params/conditions/NAME.yaml or a .yaml file ("
                        + ", ".join(known_conditions()) + "; default: %(default)s)")
    p.add_argument("--seed", type=int, default=None,
                   help="random seed of the conditions (default: the condition file's)")


def _add_bench_parser(sub: Any) -> None:
    """``smc-sim bench``'s options."""
    b = sub.add_parser("bench", help="scenarios x controllers x conditions x seeds",
                       description="Every scenario x controller x condition, several seeds per "
                                   "noisy condition, in one run: bench.json, bench.md, "
                                   "rmse_bars.png, command_psd.png.", epilog=EPILOG)
    b.add_argument("--scenarios", type=_list, default=["s1", "s2", "s3"],
                   help="comma-separated (default: s1,s2,s3)")
    b.add_argument("--controllers", type=_list, default=list(CONTROLLERS),
                   help="comma-separated (default: all: " + ",".join(CONTROLLERS) + ")")
    b.add_argument("--conditions", type=_list, default=list(bench.DEFAULT_CONDITIONS),
                   help="comma-separated; NAME@VEHICLE flies that condition on that vehicle "
                        "file (default: " + ",".join(bench.DEFAULT_CONDITIONS) + ")")
    b.add_argument("--seeds", type=int, default=3,
                   help="seeds per noisy condition (default: %(default)s)")
    b.add_argument("--workers", type=int, default=None,
                   help="processes (default: one per core)")
    b.add_argument("--json", action="store_true", help="print bench.json's cells last on stdout")
    b.add_argument("--engine", choices=("scalar", "batch"), default="scalar",
                   help="scalar: each run through the simulator's loop on a process pool; "
                        "batch: the runs of a scenario stepped together in the batch engine "
                        "(the same records: bit for bit, px4_cascade's to rounding; on the "
                        "default grid about as fast, each law's class being 13 samples) "
                        "(default: %(default)s)")
    _flight_path(b, "motors", "differentiated", 250.0)
    _common(b)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="smc-sim", description=__doc__.splitlines()[0],
                                     epilog=EPILOG)
    parser.add_argument("--version", action="version",
                        version=f"%(prog)s {package_version()}")
    sub = parser.add_subparsers(dest="command")
    run = sub.add_parser("run", help="one scenario, one controller (the default subcommand)",
                         description="Run one scenario with one controller; write history.npz, "
                                     "metrics.json and the paper's figures.", epilog=EPILOG)
    run.add_argument("--scenario", default="s1",
                     help="s1, s2, s3 or a YAML path (default: %(default)s)")
    run.add_argument("--controller", choices=CONTROLLERS, default="sosmc",
                     help="(default: %(default)s)")
    run.add_argument("--json", action="store_true", help="print the metrics JSON last on stdout")
    _flight_path(run, "ideal", "measured", None)
    _python_loop(run)
    _conditions_arg(run)
    _common(run)
    cmp_ = sub.add_parser("compare", help="several controllers on one scenario, overlaid",
                          description="Run one scenario with several controllers; overlaid "
                                      "figures and table.md.", epilog=EPILOG)
    cmp_.add_argument("--scenario", default="s3", help="(default: %(default)s)")
    cmp_.add_argument("--controllers", nargs="+", choices=CONTROLLERS,
                      default=list(PAPER_CONTROLLERS), help="(default: the paper's three)")
    _flight_path(cmp_, "ideal", "measured", None)
    _python_loop(cmp_)
    _conditions_arg(cmp_)
    _common(cmp_)
    tab = sub.add_parser("table", help="metrics table for scenarios x controllers",
                         description="Scenarios x controllers: table.md and metrics.json (the "
                                     "reproduction tables of docs/results.md).", epilog=EPILOG)
    tab.add_argument("--scenarios", nargs="+", default=["s1", "s2", "s3"])
    tab.add_argument("--controllers", nargs="+", choices=CONTROLLERS,
                     default=list(PAPER_CONTROLLERS), help="(default: the paper's three)")
    _flight_path(tab, "ideal", "measured", None)
    _python_loop(tab)
    _conditions_arg(tab)
    _common(tab)
    _add_bench_parser(sub)
    camp = sub.add_parser("campaign", help="Monte Carlo robustness campaign (Dask)",
                          description="Fly a campaign spec (params/campaigns/*.yaml: scenarios, "
                                      "controllers, conditions, samples, seed, tolerance, "
                                      "parameter distributions) on Dask; Parquet chunks as they "
                                      "finish (an interrupted campaign resumes with the same "
                                      "command), summary.json, report.md and figures.",
                          epilog=EPILOG + "; needs the campaign extra: pip install -e "
                                          "\".[campaign]\"")
    camp.add_argument("spec", metavar="SPEC.yaml",
                      help="campaign spec file (or a name under params/campaigns/)")
    camp.add_argument("--workers", type=int, default=None,
                      help="worker processes of the embedded Dask LocalCluster (default: one "
                           "per core)")
    camp.add_argument("--scheduler", default=None, metavar="tcp://HOST:8786",
                      help="an existing Dask scheduler to send the work to instead")
    camp.add_argument("--json", action="store_true",
                      help="print summary.json's object last on stdout")
    _common(camp, vehicle=False)
    sim_tune.add_parser(sub, EPILOG)
    return parser


class _Progress:
    """A progress line on stderr: redrawn on a terminal, a line per quarter otherwise."""

    def __init__(self, label: str, quiet: bool) -> None:
        self.label, self.quiet = label, quiet
        self.tty = sys.stderr.isatty()
        self.next_line = 0.0

    def __call__(self, fraction: float) -> None:
        if self.quiet:
            return
        if self.tty:
            end = "\n" if fraction >= 1.0 else ""
            print(f"\r[{self.label}] {100 * fraction:5.1f} %", end=end, file=sys.stderr,
                  flush=True)
        elif fraction >= self.next_line:
            print(f"[{self.label}] {100 * fraction:3.0f} %", file=sys.stderr, flush=True)
            self.next_line = min(1.0, fraction + 0.25)


def _run_one(scenario_name: str, controller: str, args: argparse.Namespace) -> tuple[
        params.Scenario, SimResult, dict[str, Any]]:
    scenario = params.load_scenario(scenario_name, args.params)
    vehicle = params.load_vehicle(args.params, args.vehicle)
    loop = params.load_position_loop(args.params)
    gains = params.load_gains(controller, args.params)
    params.plant_params(vehicle, scenario, params.scenario_path(scenario_name, args.params))
    conditions = load_conditions(args.conditions, args.params)
    decimation = 1 if args.rate is None else decimation_for(scenario, args.rate)
    label = f"{scenario.name} {controller} {args.actuator}" + (
        "" if conditions.ideal else f" {conditions.name}")
    res = simulate(scenario, controller, gains, vehicle, loop, args.actuator, decimation,
                   _Progress(label, args.quiet), args.euler_rates, conditions, args.seed,
                   compiled=False if args.python_loop else None)
    metrics = compute_metrics(res.history, scenario.name, controller, res.wall_s)
    metrics["actuator"] = args.actuator
    metrics["control_rate_hz"] = res.control_rate_hz
    metrics["euler_rates"] = res.euler_rates
    metrics["conditions"] = res.conditions
    metrics["seed"] = res.seed
    metrics["vehicle"] = args.vehicle or "vehicle.yaml"
    return scenario, res, metrics


def _write_run(out: Path, scenario: params.Scenario, res: SimResult, metrics: dict[str, Any],
               figures: bool) -> None:
    out.mkdir(parents=True, exist_ok=True)
    save_npz(out / "history.npz", res.history, scenario=scenario.name,
             controller=res.controller, actuator=res.actuator, conditions=res.conditions)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    if figures:
        where = "" if res.conditions == "ideal" else f", {res.conditions}"
        run_figures(res.history, out, f"{scenario.name}, {res.controller} ({res.actuator}"
                    f"{where})", res.controller, res.thrust_max_n)


def _seconds(v: float | None) -> str:
    return "never" if v is None else f"{v:.3g} s"


def _cmd_run(args: argparse.Namespace) -> int:
    scenario, res, metrics = _run_one(args.scenario, args.controller, args)
    _write_run(args.out, scenario, res, metrics, not args.no_figures)
    r = metrics["rmse"]
    print(f"{scenario.name} {args.controller}: RMSE x/y/z {r['x']:.4g} / {r['y']:.4g} / "
          f"{r['z']:.4g} m, settle z {_seconds(metrics['settle_s']['z'])}; wrote {args.out}",
          file=sys.stderr)
    if args.json:
        print(json.dumps(metrics))
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    runs, rows, thrust_max = [], [], None
    for c in args.controllers:
        scenario, res, metrics = _run_one(args.scenario, c, args)
        thrust_max = res.thrust_max_n
        _write_run(args.out / c, scenario, res, metrics, not args.no_figures)
        runs.append((c, res.history))
        rows.append(metrics)
    if not args.no_figures:
        comparison_figures(runs, args.out, f"{scenario.name} ({args.actuator})", thrust_max)
    table = metrics_table(rows)
    (args.out / "table.md").write_text(table)
    print(table)
    return 0


def _cmd_table(args: argparse.Namespace) -> int:
    rows = []
    for s in args.scenarios:
        for c in args.controllers:
            scenario, res, metrics = _run_one(s, c, args)
            _write_run(args.out / scenario.name / c, scenario, res, metrics,
                       not args.no_figures)
            rows.append(metrics)
    table = metrics_table(rows)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "table.md").write_text(table)
    (args.out / "metrics.json").write_text(json.dumps(rows, indent=2) + "\n")
    print(table)
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    unknown = [c for c in args.controllers if c not in CONTROLLERS]
    if unknown:
        raise params.ParamError(f"--controllers: unknown {unknown[0]!r} (one of "
                                f"{', '.join(CONTROLLERS)})")
    if args.seeds < 1 or (args.workers is not None and args.workers < 1):
        raise params.ParamError("--seeds and --workers must be >= 1")
    spec = bench.BenchSpec(tuple(args.scenarios), tuple(args.controllers),
                           tuple(args.conditions), args.seeds, args.rate, args.actuator,
                           args.euler_rates, args.params, args.vehicle)
    started = time.perf_counter()
    tty = sys.stderr.isatty()

    def progress(done: int, total: int) -> None:
        if args.quiet:
            return
        rate = done / max(time.perf_counter() - started, 1e-9)
        line = f"[bench] {done}/{total} runs, {rate:.2f} runs/s, ETA {(total - done) / rate:.0f} s"
        if tty:
            print("\r" + line, end="\n" if done == total else "", file=sys.stderr, flush=True)
        elif done == total or done % max(1, total // 10) == 0:
            print(line, file=sys.stderr, flush=True)

    if args.engine == "batch":
        from smc_offboard.batch import bench_runs

        records = bench_runs.run(spec, args.workers, progress)
    else:
        records = bench.run(spec, args.workers, progress)
    obj = bench.summary(spec, records, time.perf_counter() - started)
    args.out.mkdir(parents=True, exist_ok=True)
    bench.write_json(args.out / "bench.json", obj)
    (args.out / "bench.md").write_text(bench.markdown(obj))
    if not args.no_figures:
        bench_figures(obj["cells"], records, args.out)
    failed = sum(1 for r in records if r["failed"])
    print(f"bench: {len(records)} runs in {obj['wall_s']:.0f} s"
          + (f", {failed} diverged" if failed else "") + f"; wrote {args.out}", file=sys.stderr)
    if args.json:
        print(json.dumps({k: obj[k] for k in ("runs", "wall_s", "cells", "goals")},
                         default=lambda v: None))
    return 0


def _cmd_campaign(args: argparse.Namespace) -> int:
    from smc_offboard.campaign import run_campaign

    if args.workers is not None and args.workers < 1:
        raise params.ParamError("--workers must be >= 1")
    if args.workers is not None and args.scheduler is not None:
        raise params.ParamError("--workers and --scheduler: give one (the cluster has its own)")
    obj = run_campaign(args.spec, args.out, args.workers, args.scheduler, args.params,
                       not args.no_figures, args.quiet)
    worst = min(obj["cells"], key=lambda c: c["success_rate"] or 0.0)
    print(f"campaign: {obj['samples']} samples, {obj['vehicle_steps']:,} vehicle-steps in "
          f"{obj['wall_s']:.0f} s on {obj['workers']} workers; lowest success "
          f"{100 * (worst['success_rate'] or 0.0):.1f} % ({worst['scenario']} "
          f"{worst['controller']} {worst['condition']}); wrote {args.out}", file=sys.stderr)
    if args.json:
        print(json.dumps(obj))
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or (argv[0] not in SUBCOMMANDS and argv[0] not in ("-h", "--help",
                                                                   "--version")):
        argv.insert(0, "run")
    args = build_parser().parse_args(argv)
    out = getattr(args, "out", None)
    if isinstance(out, Path) and out.exists() and not out.is_dir():
        print(f"smc-sim: --out {out}: exists and is not a directory", file=sys.stderr)
        return 2
    try:
        return {"run": _cmd_run, "compare": _cmd_compare, "table": _cmd_table,
                "bench": _cmd_bench, "campaign": _cmd_campaign,
                "tune": sim_tune.cmd_tune}[args.command](args)
    except params.ParamError as exc:
        print(f"smc-sim: {exc}", file=sys.stderr)
        return 2
    except SimulationDiverged as exc:
        print(f"smc-sim: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("smc-sim: interrupted", file=sys.stderr)
        return 130


def entry() -> None:
    sys.exit(main())
