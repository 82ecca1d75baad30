"""``smc-sim bench``: every scenario x controller x condition, several seeds per noisy cell.

A run is one :func:`smc_offboard.sim.loop.simulate` call (:func:`run_one`); its record
(:func:`record`) is the metrics object plus the 95th percentile of |e| per output and the
command power above 20 Hz (Welch PSD of the commands, :mod:`smc_offboard.analysis.spectra`), on
the plant's true state. A cell aggregates its seeds (mean, and min..max of the position RMSE).
The same seeds are used for every controller of a condition, so controllers are compared on the
same noise and the same gusts. Runs go to a process pool; each is fully determined by
(scenario, controller, condition, seed), so the result does not depend on the number of
workers.

The batch engine flies the same grid to the same records (:mod:`smc_offboard.batch.bench_runs`:
each run's history from ``batch.history``; bit for bit but ``px4_cascade``'s, equal to
rounding; ``tests/test_bench_batch.py``). ``smc-sim bench`` stays on :func:`simulate`: on this
grid, 13 samples per control class, the engine's fixed cost per row and class (links, laws,
mixer) outweighs its vector width, so it is no faster than the scalar loop (the default 195
runs on 2 workers, ``bench/bench_speed.py``, 2026-12-24, the machine loaded 3-4: 455 s against
420 s; apart, 508 CPU-s against 271); and ``sim`` does not import ``batch``
(docs/architecture.md).
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import json
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from smc_offboard.analysis.metrics import OUTPUTS, compute_metrics, tracking_errors
from smc_offboard.analysis.spectra import CHATTER_BAND_HZ, band_power, welch_psd
from smc_offboard.conditions import load_conditions
from smc_offboard.core import params
from smc_offboard.core.history import COMMAND_COLUMNS
from smc_offboard.sim.loop import SimulationDiverged, decimation_for, simulate

BASELINE = "px4_cascade"

#: The default grid's conditions: the Pelican's four, and PX4 SIH's world (its EKF2, fitted to
#: the shared logs) on SIH's airframe, whose drag is in its vehicle file.
DEFAULT_CONDITIONS = ("ideal", "px4-ekf", "windy", "field", "px4-sih@px4-sihsim-quadx")

#: The goals of ``sosmc_hw`` against the baseline in the same run (issue: 250 Hz, motors,
#: px4-ekf and windy): RMSE ratio per axis, thrust total-variation ratio, saturated steps.
GOALS: dict[str, Any] = {"conditions": ("px4-ekf", "windy"),
                         "rmse_ratio": {"s1": 1.0, "s2": 0.2, "s3": 0.2},
                         "thrust_tv_ratio": 3.0,
                         "saturated": {"s1": 0.05, "s2": 0.0, "s3": 0.0}}


@dataclass(frozen=True)
class BenchSpec:
    """What to run: the grid, the seeds per noisy condition and the flight path."""

    scenarios: tuple[str, ...]
    controllers: tuple[str, ...]
    conditions: tuple[str, ...]
    seeds: int = 3
    rate_hz: float = 250.0
    actuator: str = "motors"
    euler_rates: str = "differentiated"
    params_dir: Path = params.PARAMS_DIR
    vehicle: str | None = None  # params/vehicles/NAME.yaml or a file; None: vehicle.yaml


@dataclass(frozen=True)
class RunKey:
    scenario: str
    controller: str
    condition: str
    seed: int


def split_condition(cell: str) -> tuple[str, str | None]:
    """``px4-sih@px4-sihsim-quadx`` -> (condition, vehicle): a condition flown on the vehicle
    whose world it is (its airframe's drag is in the vehicle file); plain ``windy`` -> (windy,
    None), the bench's vehicle."""
    name, _, vehicle = cell.partition("@")
    return name, vehicle or None


def run_keys(spec: BenchSpec) -> list[RunKey]:
    """The grid; the ideal condition is deterministic and gets one seed."""
    keys = []
    for cname in spec.conditions:
        c = load_conditions(split_condition(cname)[0], spec.params_dir)
        seeds = [c.seed] if c.ideal else [1000 * c.seed + i for i in range(spec.seeds)]
        for s in spec.scenarios:
            for ctrl in spec.controllers:
                keys += [RunKey(s, ctrl, cname, seed) for seed in seeds]
    return keys


def check(spec: BenchSpec) -> None:
    """Load every file the grid needs once, so that a bad one fails before any run."""
    for cname in spec.conditions:
        name, vehicle = split_condition(cname)
        load_conditions(name, spec.params_dir)
        params.load_vehicle(spec.params_dir, vehicle or spec.vehicle)
    for s in spec.scenarios:
        sc = params.load_scenario(s, spec.params_dir)
        params.plant_params(params.load_vehicle(spec.params_dir, spec.vehicle), sc,
                            params.scenario_path(s, spec.params_dir))
        decimation_for(sc, spec.rate_hz)
    for c in spec.controllers:
        params.load_gains(c, spec.params_dir)


def record(key: RunKey, spec: BenchSpec, h: Mapping[str, np.ndarray] | None, failed: str | None,
           wall_s: float, control_rate_hz: float, link: dict[str, int]) -> dict[str, Any]:
    """One run's record (no history) from its history ``h`` (None with ``failed``, the
    divergence's text): metrics, p95 |e|, power above 20 Hz, thrust and tau_x PSD."""
    sc = params.load_scenario(key.scenario, spec.params_dir)
    name = sc.name
    rec: dict[str, Any] = {**dataclasses.asdict(key), "scenario": name}
    if h is None or failed is not None:
        rec.update(metrics=None, failed=failed)
        return rec
    m = compute_metrics(h, name, key.controller, wall_s)
    m.update(actuator=spec.actuator, control_rate_hz=control_rate_hz,
             euler_rates=spec.euler_rates, conditions=key.condition, seed=key.seed, link=link)
    errors = tracking_errors(h)
    m["p95_abs_error"] = {k: float(np.percentile(np.abs(errors[k]), 95)) for k in OUTPUTS}
    fs = 1.0 / sc.ts_s
    power, psd = {}, {}
    for key_name, col in zip(("thrust", "tau_x", "tau_y", "tau_z"), COMMAND_COLUMNS,
                             strict=True):
        f, p = welch_psd(h[col], fs)
        power[key_name] = band_power(f, p, CHATTER_BAND_HZ)
        if key_name in ("thrust", "tau_x"):
            psd[key_name] = p.tolist()
    m["power_above_20hz"] = power
    rec.update(metrics=m, failed=None, psd_f_hz=f.tolist(), psd=psd)
    return rec


def run_one(key: RunKey, spec: BenchSpec) -> dict[str, Any]:
    """One run's record through :func:`simulate`."""
    d = spec.params_dir
    sc = params.load_scenario(key.scenario, d)
    cname, vehicle = split_condition(key.condition)
    try:
        res = simulate(sc, key.controller, params.load_gains(key.controller, d),
                       params.load_vehicle(d, vehicle or spec.vehicle),
                       params.load_position_loop(d), spec.actuator,
                       decimation_for(sc, spec.rate_hz), euler_rates=spec.euler_rates,
                       conditions=load_conditions(cname, d), seed=key.seed)
    except SimulationDiverged as exc:
        return record(key, spec, None, str(exc), 0.0, 0.0, {})
    return record(key, spec, res.history, None, res.wall_s, res.control_rate_hz, res.link)


def _mean(values: Sequence[float | None]) -> float | None:
    v = [x for x in values if x is not None and math.isfinite(x)]
    return float(np.mean(v)) if len(v) == len(values) and v else None


def aggregate(records: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One cell per (scenario, controller, condition): seed means and the seeds' runs."""
    cells: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for r in records:
        cells.setdefault((r["scenario"], r["controller"], r["condition"]), []).append(r)
    out = []
    for (s, c, cond), runs in cells.items():
        ok = [r["metrics"] for r in runs if r["metrics"] is not None]
        cell: dict[str, Any] = {"scenario": s, "controller": c, "conditions": cond,
                                "seeds": [r["seed"] for r in runs],
                                "failed": [r["failed"] for r in runs if r["failed"]],
                                "runs": [r["metrics"] for r in runs]}
        if len(ok) == len(runs):
            cell["rmse"] = {k: _mean([m["rmse"][k] for m in ok]) for k in OUTPUTS}
            cell["rmse_xyz_range"] = [min(_norm(m) for m in ok), max(_norm(m) for m in ok)]
            cell["p95_abs_error"] = {k: _mean([m["p95_abs_error"][k] for m in ok])
                                     for k in OUTPUTS}
            cell["chattering"] = {k: _mean([m["chattering"][k] for m in ok])
                                  for k in ok[0]["chattering"]}
            cell["power_above_20hz"] = {k: _mean([m["power_above_20hz"][k] for m in ok])
                                        for k in ok[0]["power_above_20hz"]}
            cell["saturated_fraction"] = _mean([m["saturated_fraction"] for m in ok])
            cell["thrust_n"] = {"min": min(m["thrust_n"]["min"] for m in ok),
                                "max": max(m["thrust_n"]["max"] for m in ok)}
        out.append(cell)
    return out


def _norm(m: dict[str, Any]) -> float:
    r = m["rmse"]
    return float(math.sqrt(r["x"] ** 2 + r["y"] ** 2 + r["z"] ** 2))


def goal_checks(cells: Sequence[dict[str, Any]], controller: str = "sosmc_hw") -> (
        list[dict[str, Any]]):
    """The issue's goals for ``controller`` against :data:`BASELINE` in the same run."""
    index = {(c["scenario"], c["controller"], c["conditions"]): c for c in cells}
    out = []
    for (s, ctrl, cond), cell in index.items():
        base = index.get((s, BASELINE, cond))
        if ctrl != controller or base is None or cond not in GOALS["conditions"]:
            continue
        row: dict[str, Any] = {"scenario": s, "conditions": cond}
        if "rmse" not in cell or "rmse" not in base:
            row.update(ok=False, why="a run failed")
            out.append(row)
            continue
        limit = GOALS["rmse_ratio"].get(s, 1.0)
        ratios = {k: cell["rmse"][k] / base["rmse"][k] if base["rmse"][k] > 0 else math.inf
                  for k in ("x", "y", "z")}
        tv = (cell["chattering"]["thrust"] / base["chattering"]["thrust"]
              if base["chattering"]["thrust"] > 0 else math.inf)
        sat_limit = GOALS["saturated"].get(s, 0.0)
        sat = cell["saturated_fraction"] or 0.0
        row.update(rmse_ratio=ratios, rmse_ratio_limit=limit, thrust_tv_ratio=tv,
                   thrust_tv_limit=GOALS["thrust_tv_ratio"], saturated=sat,
                   saturated_limit=sat_limit,
                   ok=max(ratios.values()) <= limit and tv <= GOALS["thrust_tv_ratio"]
                   and sat <= sat_limit)
        out.append(row)
    return out


def run(spec: BenchSpec, workers: int | None = None,
        progress: Callable[[int, int], None] | None = None) -> list[dict[str, Any]]:
    """Every run of the grid, in grid order, each through :func:`run_one` (the reference of
    :func:`smc_offboard.batch.bench_runs.run`), on a process pool of ``workers``."""
    check(spec)
    keys = run_keys(spec)
    workers = workers or os.cpu_count() or 1
    records: list[dict[str, Any] | None] = [None] * len(keys)
    if workers == 1:
        for i, k in enumerate(keys):
            records[i] = run_one(k, spec)
            if progress:
                progress(i + 1, len(keys))
    else:
        with cf.ProcessPoolExecutor(max_workers=workers) as pool:
            futures = {pool.submit(run_one, k, spec): i for i, k in enumerate(keys)}
            for done, fut in enumerate(cf.as_completed(futures), 1):
                records[futures[fut]] = fut.result()
                if progress:
                    progress(done, len(keys))
    return [r for r in records if r is not None]


def summary(spec: BenchSpec, records: Sequence[dict[str, Any]], wall_s: float) -> dict[str, Any]:
    """The ``bench.json`` object."""
    cells = aggregate(records)
    return {"spec": {**dataclasses.asdict(spec), "params_dir": str(spec.params_dir)},
            "runs": len(records), "wall_s": wall_s, "baseline": BASELINE,
            "cells": cells, "goals": goal_checks(cells)}


def json_safe(v: Any) -> Any:
    """JSON-safe: non-finite floats -> None, through dicts, lists and tuples."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: json_safe(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [json_safe(x) for x in v]
    return v


def write_json(path: Path, obj: Any) -> None:
    path.write_text(json.dumps(json_safe(obj), indent=1) + "\n")


def _mm(v: float | None) -> str:
    if v is None:
        return "—"
    return f"{1e3 * v:.3g}" if v < 10 else f"{v:.3g} m"


def _g(v: float | None, digits: int = 3) -> str:
    return "—" if v is None else f"{v:.{digits}g}"


def markdown(obj: dict[str, Any]) -> str:
    """``bench.md``: one table per condition, then the goals."""
    spec = obj["spec"]
    lines = [f"# smc-sim bench: {obj['runs']} runs in {obj['wall_s']:.0f} s",
             "",
             f"{spec['actuator']} actuator, {spec['rate_hz']:g} Hz control, Euler rates "
             f"{spec['euler_rates']}; {spec['seeds']} seeds per noisy condition (ideal: one); "
             "means over the seeds, on the plant's true state. RMSE and p95 |e| in mm; "
             "TV = thrust total variation per second; P>20 Hz = thrust power above 20 Hz.", ""]
    by_cond: dict[str, list[dict[str, Any]]] = {}
    for c in obj["cells"]:
        by_cond.setdefault(c["conditions"], []).append(c)
    for cond, cells in by_cond.items():
        lines += [f"## {cond}", "",
                  "| scenario | controller | RMSE x | RMSE y | RMSE z | RMSE ψ [mrad] | "
                  "p95 \\|e\\| x/y/z | TV [N/s] | P>20 Hz [N²] | saturated |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for c in cells:
            if "rmse" not in c:
                lines.append(f"| {c['scenario']} | {c['controller']} | failed: "
                             f"{c['failed'][0][:60]} |||||||| ")
                continue
            r, p = c["rmse"], c["p95_abs_error"]
            sat = c["saturated_fraction"]
            lines.append(
                f"| {c['scenario']} | {c['controller']} | {_mm(r['x'])} | {_mm(r['y'])} | "
                f"{_mm(r['z'])} | {_g(1e3 * r['psi'])} | {_mm(p['x'])} / {_mm(p['y'])} / "
                f"{_mm(p['z'])} | {_g(c['chattering']['thrust'])} | "
                f"{_g(c['power_above_20hz']['thrust'])} | "
                f"{'—' if sat is None else f'{100 * sat:.1f} %'} |")
        lines.append("")
    if obj["goals"]:
        lines += ["## Goals: sosmc_hw against px4_cascade in the same run", "",
                  "| conditions | scenario | RMSE ratio x / y / z (limit) | thrust TV ratio "
                  "(limit) | saturated (limit) | met |", "|---|---|---|---|---|---|"]
        for g in obj["goals"]:
            if "rmse_ratio" not in g:
                lines.append(f"| {g['conditions']} | {g['scenario']} | {g['why']} | | | no |")
                continue
            rr = g["rmse_ratio"]
            lines.append(
                f"| {g['conditions']} | {g['scenario']} | {rr['x']:.2f} / {rr['y']:.2f} / "
                f"{rr['z']:.2f} (≤ {g['rmse_ratio_limit']:g}) | {g['thrust_tv_ratio']:.2f} "
                f"(≤ {g['thrust_tv_limit']:g}) | {100 * g['saturated']:.1f} % "
                f"(≤ {100 * g['saturated_limit']:g} %) | {'yes' if g['ok'] else 'no'} |")
        lines.append("")
    return "\n".join(lines)
