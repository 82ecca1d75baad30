"""What ``smc-sim tune`` writes: ``DIR/gains/sosmc_hw.yaml`` (the gains loader's file, with its
provenance as comments), ``DIR/tune.json``, ``DIR/tune.md`` and ``DIR/convergence.png``."""

from __future__ import annotations

import dataclasses
import datetime
import json
import os
import shutil
from pathlib import Path
from typing import Any

import yaml

from smc_offboard.core import params
from smc_offboard.tune.run import Result
from smc_offboard.tune.space import gains_dict


def _atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def provenance(r: Result) -> dict[str, Any]:
    """Who made these gains, from what (also the gains file's header)."""
    c, h = r.problem.cfg, r.holdout
    return {"vehicle": c.vehicle, "conditions": c.conditions, "scenarios": list(c.scenarios),
            "budget": c.budget, "popsize": c.popsize, "draws": c.draws,
            "holdout_draws": c.holdout_draws, "tuning_seed": c.seed, "holdout_seed": h["seed"],
            "beyond_authority_skipped": {"tuning": h["tuning_excluded"],
                                         "holdout": h["excluded"]},
            "rate_hz": c.rate_hz, "tune_duration_s": c.tune_duration_s,
            "holdout_duration_s": c.holdout_duration_s,
            "validation_seed": r.selection["seed"],
            "chosen_fraction": r.selection["chosen_fraction"],
            "start": str(c.start) if c.start else "the project's hand gains (params/gains)",
            "objective_before_m": h["objective_before"],
            "objective_after_m": h["objective_after"],
            "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "cma_version": r.cma_version, "wall_s": round(r.wall_s, 1), "workers": r.workers}


def gains_yaml(r: Result) -> str:
    prov = provenance(r)
    lines = ["# sosmc_hw gains tuned by `smc-sim tune` (CMA-ES, src/smc_offboard/tune/): robust",
             "# objective = mean over scenarios of (mean + 2 std over draws of max(RMSE x, y, z)),",
             "# with saturation and thrust-variation constraints, and no scenario and no nominal",
             "# (ideal) axis worse than the start's; written: the point of the segment from the",
             "# start to CMA-ES's final mean (chosen_fraction) best on whole validation flights",
             "# with no scenario and no whole nominal axis worse; before/after on held-out",
             "# draws in tune.md next to this directory.", "#"]
    lines += [f"# {k}: {v}" for k, v in prov.items()]
    body = yaml.safe_dump(gains_dict(r.tuned), sort_keys=False, default_flow_style=None,
                          width=100)
    return "\n".join(lines) + "\n" + body


def tune_json(r: Result) -> dict[str, Any]:
    p = r.problem
    return {"provenance": provenance(r), "parameters": p.space.names,
            "bounds": {n: [float(lo), float(hi)] for n, lo, hi in zip(
                p.space.names, p.space.from_unit(p.space.lower_u),
                p.space.from_unit(p.space.upper_u), strict=True)},
            "start": dict(zip(p.space.names, p.space.values(p.start).tolist(), strict=True)),
            "best": dict(zip(p.space.names, p.space.values(r.tuned).tolist(), strict=True)),
            "best_gains": gains_dict(r.tuned),
            "limits": dataclasses.asdict(p.cfg.limits),
            "history": [dataclasses.asdict(g) for g in r.history], "holdout": r.holdout,
            "selection": r.selection}


def _mm(v: float | None) -> str:
    return "—" if v is None else f"{1000 * v:.0f}"


def _side(s: dict[str, Any]) -> str:
    r, n = s["rmse_mean_m"], s["nominal_rmse_m"]
    bad = f" ({s['unbounded']} unbounded)" if s["unbounded"] else ""
    return (f"{_mm(s['robust_m'])}{bad} | {_mm(r['x'])} / {_mm(r['y'])} / {_mm(r['z'])} | "
            f"{100 * s['saturated_fraction']:.2f} % | {s['thrust_tv_1_s']:.2f} | "
            f"{n['x'] * 1000:.2f} / {n['y'] * 1000:.2f} / {n['z'] * 1000:.2f}")


def _ranges(indices: list[int]) -> str:
    """[0, 1, 2, 5, 7, 8] -> '0-2, 5, 7-8'."""
    runs: list[list[int]] = []
    for i in indices:
        if runs and i == runs[-1][-1] + 1:
            runs[-1].append(i)
        else:
            runs.append([i])
    return ", ".join(f"{r[0]}-{r[-1]}" if len(r) > 1 else f"{r[0]}" for r in runs)


def tune_md(r: Result) -> str:
    c, h = r.problem.cfg, r.holdout
    gain = 100.0 * (1.0 - h["objective_after"] / h["objective_before"])
    flights = (f"flights cut to {c.holdout_duration_s:g} s" if c.holdout_duration_s
               else "whole flights")
    out = [f"# sosmc_hw tuned for `{c.vehicle}` under `{c.conditions}`", "",
           f"Robust objective on {h['draws']} held-out draws (seed {h['seed']}, {flights}, "
           f"{c.rate_hz:g} Hz, motors, differentiated Euler rates): **{_mm(h['objective_before'])}"
           f" mm → {_mm(h['objective_after'])} mm ({abs(gain):.1f} % "
           f"{'better' if gain >= 0 else 'worse'})**. Tuned with "
           f"{c.budget} candidate evaluations (popsize {c.popsize}, {c.draws} draws per "
           f"generation, flights cut to {c.tune_duration_s:g} s), seed {c.seed}, "
           f"{r.wall_s:.0f} s on {r.workers} worker(s), cma {r.cma_version}.", "",
           f"Draws within the vehicle's authority only (drag at the drawn wind plus two gust "
           f"sigmas against g tan of the tilt limit): {h['excluded']} held-out and "
           f"{h['tuning_excluded']} tuning draws beyond it skipped, "
           f"held-out draws {_ranges(h['indices'])} of the seed flown.", "",
           "Robust: mean + 2 std over the draws of max(RMSE x, y, z), mm. RMSE: mean over the "
           "bounded draws, mm. Saturated: share of the law's commands the mixer had to change. "
           "Thrust TV: total variation of the thrust command / (m g), per second. Nominal: "
           "RMSE x / y / z (mm) of the whole flight on the vehicle file itself under `ideal`.",
           "",
           "| scenario | before: robust | RMSE x / y / z | saturated | thrust TV | nominal "
           "| after: robust | RMSE x / y / z | saturated | thrust TV | nominal |",
           "|---|---|---|---|---|---|---|---|---|---|---|"]
    for row in h["scenarios"]:
        out.append(f"| {row['scenario']} | {_side(row['before'])} | {_side(row['after'])} |")
    lim = c.limits
    out += ["", f"Better on every criterion (the objective and each scenario's robust error "
            f"lower, no whole nominal axis above {lim.nominal_max:g} x max(before, "
            f"{1000 * lim.nominal_floor_m:g} mm)): "
            f"**{'yes' if h['better_everywhere'] else 'no'}**."]
    out += ["", *selection_md(r)]
    out += ["", "Before: " + (str(c.start) if c.start else "the project's hand gains") +
            "; after: `gains/sosmc_hw.yaml`. Convergence: `convergence.png`; every number: "
            "`tune.json`. This directory is a parameter directory (the other files copied from "
            f"`{c.params_dir}`, `vehicle.yaml` the tuned vehicle's unless it was there): "
            f"`smc-offboard --controller sosmc_hw --params {r.problem.cfg.out}` flies these "
            "gains.", ""]
    return "\n".join(out)


def selection_md(r: Result) -> list[str]:
    """The choice on whole flights (tune/select.py) as a sentence and a table."""
    s = r.selection
    out = [f"Written: the point a = {s['chosen_fraction']:g} of the segment u(a) = u_start + a "
           f"(u_mean - u_start) (a = 1: CMA-ES's final mean, 0: the start), the admissible one "
           f"(no validation scenario's robust error above the start's, no whole nominal axis "
           f"above {s['nominal_max']:g} x the start's or the floor) with the lowest "
           f"objective on {s['draws']} validation draws (seed {s['seed']}, whole flights; the "
           "held-out draws take no part in the choice).", "",
           "| a | validation objective (mm) | constraint excess | admissible | "
           + " | ".join(f"nominal {sc} x / y / z (mm)" for sc in s["nominal_rmse_m"]) + " |",
           "|---|---|---|---|" + "---|" * len(s["nominal_rmse_m"])]
    for i, a in enumerate(s["fractions"]):
        nom = " | ".join(" / ".join(f"{1000 * v:.2f}" for v in rows[i])
                         for rows in s["nominal_rmse_m"].values())
        out.append(f"| {a:g} | {_mm(s['objective_m'][i])} | {s['violation'][i]:.3g} | "
                   f"{'yes' if s['admissible'][i] else 'no'} | {nom} |")
    return out


def convergence_png(r: Result, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    hist = r.history
    ev = [g.evaluations for g in hist]
    fig, (ax, rel) = plt.subplots(2, 1, figsize=(7, 6), sharex=True,
                                  gridspec_kw={"height_ratios": [2, 1]})
    ax.plot(ev, [1000 * g.best for g in hist], "o-", ms=3, label="best candidate")
    ax.plot(ev, [1000 * g.median for g in hist], "-", alpha=0.6, label="median candidate")
    ax.plot(ev, [1000 * g.mean_candidate for g in hist], "s-", ms=3, label="CMA mean")
    ax.plot(ev, [1000 * g.start for g in hist], "k--", label="start gains (same draws)")
    ax.set_ylabel("penalised robust objective (mm)")
    ax.set_yscale("log")
    ax.set_title(f"sosmc_hw on {Path(r.problem.cfg.vehicle).stem}: CMA-ES, "
                 f"{r.problem.cfg.draws} new draws per generation")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    rel.plot(ev, [g.mean_candidate / g.start for g in hist], "s-", ms=3, color="C2",
             label="CMA mean / start")
    rel.plot(ev, [g.best / g.start for g in hist], "o-", ms=3, color="C0",
             label="best / start")
    rel.axhline(1.0, color="k", ls="--", lw=1)
    rel.set_xlabel("candidate evaluations")
    rel.set_ylabel("ratio (same draws)")
    rel.grid(True, alpha=0.3)
    rel.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def complete_params_dir(r: Result, out: Path) -> int:
    """Make ``out`` a parameter directory (``smc-offboard --params DIR``, ``smc-sim --params
    DIR``): every file of the tuning's ``--params`` directory that ``out`` does not have yet,
    with ``vehicle.yaml`` the tuned vehicle's file (unless ``out`` has one, e.g. from ``smc-log
    identify``); never overwrites. Returns the number of files copied."""
    cfg = r.problem.cfg
    src_dir = Path(cfg.params_dir)
    copied = 0
    for src in sorted(src_dir.rglob("*.yaml")):
        rel = src.relative_to(src_dir)
        dst = out / rel
        if dst.exists() or rel == Path("gains", "sosmc_hw.yaml"):
            continue
        if rel == Path("vehicle.yaml"):
            src = params.vehicle_path(cfg.vehicle, src_dir)
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src, dst)
        copied += 1
    return copied


def write(r: Result, out: Path, figures: bool = True) -> None:
    (out / "gains").mkdir(parents=True, exist_ok=True)
    complete_params_dir(r, out)
    _atomic(out / "gains" / "sosmc_hw.yaml", gains_yaml(r))
    _atomic(out / "tune.json", json.dumps(tune_json(r), indent=1) + "\n")
    _atomic(out / "tune.md", tune_md(r))
    if figures:
        convergence_png(r, out / "convergence.png")
