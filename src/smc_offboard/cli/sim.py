"""``smc-sim``: the paper's simulation study in one process, without MAVLink.

    smc-sim --scenario s1 --controller sosmc --out DIR [--actuator ideal|motors] [--json]
    smc-sim compare --scenario s3 --out DIR        # all three controllers, overlaid
    smc-sim table --out DIR                        # s1-s3 x three controllers, Markdown table
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from smc_offboard import params
from smc_offboard.analysis.metrics import compute_metrics
from smc_offboard.analysis.plots import comparison_figures, run_figures
from smc_offboard.analysis.report import metrics_table
from smc_offboard.control import CONTROLLERS
from smc_offboard.history import save_npz
from smc_offboard.sim import EULER_RATE_SOURCES, SimResult, SimulationDiverged, simulate

SUBCOMMANDS = ("run", "compare", "table")


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, required=True, help="output directory")
    p.add_argument("--actuator", choices=("ideal", "motors"), default="ideal",
                   help="ideal: (T, tau) applied unsaturated, the paper's setting (default); "
                        "motors: mixer with 0 <= Omega^2 <= Omega_max^2 and motor lag")
    p.add_argument("--rate", type=float, default=None, metavar="HZ",
                   help="control rate (default: 1/Ts of the scenario, 1 kHz)")
    p.add_argument("--euler-rates", choices=EULER_RATE_SOURCES, default="measured",
                   help="measured: the controller gets the plant's true Euler rates (a "
                        "disturbance on (23)-(24) included), the paper's setting (default); "
                        "rebuilt: W omega from the body rates, as over MAVLink")
    p.add_argument("--params", type=Path, default=params.PARAMS_DIR, metavar="DIR",
                   help=f"parameter directory (default {params.PARAMS_DIR})")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--quiet", action="store_true", help="no progress line on stderr")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="smc-sim", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command")
    run = sub.add_parser("run", help="one scenario, one controller (the default subcommand)")
    run.add_argument("--scenario", default="s1", help="s1, s2, s3 or a YAML path")
    run.add_argument("--controller", choices=CONTROLLERS, default="sosmc")
    run.add_argument("--json", action="store_true", help="print the metrics JSON last on stdout")
    _common(run)
    cmp_ = sub.add_parser("compare", help="all three controllers on one scenario")
    cmp_.add_argument("--scenario", default="s3")
    cmp_.add_argument("--controllers", nargs="+", choices=CONTROLLERS, default=list(CONTROLLERS))
    _common(cmp_)
    tab = sub.add_parser("table", help="metrics table for scenarios x controllers")
    tab.add_argument("--scenarios", nargs="+", default=["s1", "s2", "s3"])
    tab.add_argument("--controllers", nargs="+", choices=CONTROLLERS, default=list(CONTROLLERS))
    _common(tab)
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
    vehicle = params.load_vehicle(args.params)
    loop = params.load_position_loop(args.params)
    gains = params.load_gains(controller, args.params)
    params.plant_params(vehicle, scenario, params.scenario_path(scenario_name, args.params))
    decimation = 1
    if args.rate is not None:
        decimation = max(1, round(1.0 / (args.rate * scenario.ts_s)))
    res = simulate(scenario, controller, gains, vehicle, loop, args.actuator, decimation,
                   _Progress(f"{scenario.name} {controller} {args.actuator}", args.quiet),
                   args.euler_rates)
    metrics = compute_metrics(res.history, scenario.name, controller, res.wall_s)
    metrics["actuator"] = args.actuator
    metrics["control_rate_hz"] = res.control_rate_hz
    metrics["euler_rates"] = res.euler_rates
    return scenario, res, metrics


def _write_run(out: Path, scenario: params.Scenario, res: SimResult, metrics: dict[str, Any],
               figures: bool) -> None:
    out.mkdir(parents=True, exist_ok=True)
    save_npz(out / "history.npz", res.history, scenario=scenario.name,
             controller=res.controller, actuator=res.actuator)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    if figures:
        run_figures(res.history, out, f"{scenario.name}, {res.controller} ({res.actuator})",
                    res.controller)


def _cmd_run(args: argparse.Namespace) -> int:
    scenario, res, metrics = _run_one(args.scenario, args.controller, args)
    _write_run(args.out, scenario, res, metrics, not args.no_figures)
    print(f"{scenario.name} {args.controller}: RMSE z {metrics['rmse']['z']:.4g} m, "
          f"settle z {metrics['settle_s']['z']} s; wrote {args.out}", file=sys.stderr)
    if args.json:
        print(json.dumps(metrics))
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    runs, rows = [], []
    for c in args.controllers:
        scenario, res, metrics = _run_one(args.scenario, c, args)
        _write_run(args.out / c, scenario, res, metrics, not args.no_figures)
        runs.append((c, res.history))
        rows.append(metrics)
    if not args.no_figures:
        comparison_figures(runs, args.out, f"{scenario.name} ({args.actuator})")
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


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or (argv[0] not in SUBCOMMANDS and argv[0] not in ("-h", "--help")):
        argv.insert(0, "run")
    args = build_parser().parse_args(argv)
    try:
        return {"run": _cmd_run, "compare": _cmd_compare, "table": _cmd_table}[args.command](args)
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
