"""``smc-offboard``'s results: history.npz, metrics.json (whole or not at all), the figures
and the one-line summary; an envelope breach (``envelope_breach``) and a shadow flight's
go / no-go (``shadow``) included."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import Any

from smc_offboard.analysis.metrics import compute_metrics
from smc_offboard.analysis.plots import run_figures
from smc_offboard.conditions import Conditions
from smc_offboard.core import params
from smc_offboard.core.history import save_npz
from smc_offboard.logs.evaluate import nan_to_none
from smc_offboard.offboard.flight_record import TRUTH_HIL, FlightResult


def write_json(path: Path, obj: Any) -> None:
    """Whole or not at all: a temporary file renamed over ``path``."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(obj, indent=2) + "\n")
    os.replace(tmp, path)


def write_breach_only(out: Path, breach: dict[str, Any]) -> None:
    """metrics.json of a flight handed back before its scored phase had two steps."""
    write_json(out / "metrics.json", nan_to_none({
        "envelope_breach": breach, "scenario_completed": False, "completed": False}))


def write_outputs(args: argparse.Namespace, result: FlightResult, scenario: params.Scenario,
                  conditions: Conditions | None) -> dict[str, Any]:
    """history.npz, metrics.json (``scenario_completed`` says whether the scored phase reached
    its end), then the figures; returns the metrics."""
    h = result.history
    metrics = compute_metrics(h, scenario.name, args.controller, result.wall_s)
    metrics.update({"actuator": f"mavlink:{result.output}", "output": result.output,
                    "output_reason": result.output_reason,
                    "autopilot_version": result.autopilot_version,
                    "control_rate_hz": args.rate, "euler_rates": args.euler_rates,
                    "scenario_completed": result.scenario_completed,
                    "completed": result.scenario_completed,
                    "link": result.link_stats, "truth": result.truth,
                    "envelope_breach": result.envelope_breach})
    if result.truth_check is not None:
        metrics["truth_check"] = result.truth_check
    if result.calibration is not None:
        metrics["calibration"] = result.calibration
    metrics["takeoff_point_enu_m"] = (None if result.anchor_enu_m is None
                                      else list(result.anchor_enu_m))
    metrics["vehicle"] = args.vehicle or "vehicle.yaml"
    if result.truth == TRUTH_HIL and result.telemetry_history is not None:
        seen = compute_metrics(result.telemetry_history, scenario.name, args.controller)
        metrics["telemetry_rmse"] = seen["rmse"]  # what the estimate made it look like
    if conditions is not None:
        metrics["conditions"] = conditions.name
        metrics["seed"] = conditions.seed if args.seed is None else args.seed
    columns = dict(h)
    if result.shadow is not None:
        metrics["shadow"] = result.shadow["summary"]
        columns.update(result.shadow["columns"])
    metrics = nan_to_none(metrics)  # JSON has no NaN (no commands with --output position)
    save_npz(args.out / "history.npz", columns, scenario=scenario.name,
             controller=args.controller)
    write_json(args.out / "metrics.json", metrics)
    if not args.no_figures:
        flown = "" if result.scenario_completed else (
            f", interrupted at {float(h['t_s'][-1]):.2f} of {scenario.duration_s:g} s")
        run_figures(h, args.out, f"{scenario.name}, {args.controller} over MAVLink "
                                 f"({result.output}, {args.rate:g} Hz{flown})", args.controller)
    return metrics


def summary(metrics: dict[str, Any], scenario: params.Scenario, args: argparse.Namespace,
            completed: bool, t_end: float) -> str:
    r = metrics["rmse"]
    rmse = "/".join("n/a" if r[k] is None else f"{r[k]:.4f}" for k in ("x", "y", "z"))
    phase = "" if completed else (f" (scored phase incomplete: {t_end:.2f} of "
                                  f"{scenario.duration_s:g} s)")
    return (f"smc-offboard: {scenario.name} {args.controller}: RMSE x/y/z {rmse} m{phase}; "
            f"wrote {args.out}")


__all__ = ["summary", "write_breach_only", "write_json", "write_outputs"]
