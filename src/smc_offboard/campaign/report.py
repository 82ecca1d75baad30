"""What a campaign reports: per (scenario, controller, condition) cell the success rate with
its Wilson 95 % interval, RMSE and max-error quantiles, the worst samples, and the sensitivity
of failure to each parameter (``summary.json``, ``report.md``).

Quantiles are sample values (inverted CDF, no interpolation); an unbounded flight counts as an
infinite error (``null`` in JSON when a quantile falls on one). Sensitivity: each parameter's
samples in at most :data:`BINS` equal-count bins of :data:`PER_BIN` samples or more (one bin
per value when it has fewer distinct values), the success rate per bin, its spread (max - min)
and the mutual information between bin and outcome in bits; parameters are ranked by the
mutual information.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from smc_offboard.batch.setup import AXES
from smc_offboard.campaign.spec import Plan

Z95 = 1.959963984540054
BINS = 8
PER_BIN = 25
WORST = 5


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k / n (E. B. Wilson, JASA 1927)."""
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    lo = 0.0 if k == 0 else max(0.0, centre - half)  # exact at the ends (rounding)
    hi = 1.0 if k == n else min(1.0, centre + half)
    return (lo, hi)


def quantile(v: np.ndarray, q: float) -> float:
    return float(np.quantile(v, q, method="inverted_cdf")) if len(v) else math.nan


def _bins(v: np.ndarray) -> tuple[np.ndarray, list[tuple[float, float]]]:
    """Bin index per sample and each bin's [lo, hi]: at most :data:`BINS` and at least
    :data:`PER_BIN` samples per bin on average (two bins at the least)."""
    distinct = np.unique(v)
    bins = min(BINS, max(2, len(v) // PER_BIN))
    if len(distinct) <= bins:
        return np.searchsorted(distinct, v), [(float(d), float(d)) for d in distinct]
    edges = np.unique(np.quantile(v, np.linspace(0.0, 1.0, bins + 1)))
    ids = np.clip(np.searchsorted(edges, v, side="right") - 1, 0, len(edges) - 2)
    return ids, [(float(edges[i]), float(edges[i + 1])) for i in range(len(edges) - 1)]


def mutual_information(ids: np.ndarray, ok: np.ndarray) -> float:
    """I(bin; outcome) in bits, from the joint frequencies."""
    n = len(ids)
    mi = 0.0
    for b in np.unique(ids):
        in_b = ids == b
        pb = in_b.sum() / n
        for o in (True, False):
            po = (ok == o).sum() / n
            pbo = (in_b & (ok == o)).sum() / n
            if pbo > 0:
                mi += pbo * math.log2(pbo / (pb * po))
    return mi


def sensitivity(values: Mapping[str, np.ndarray], ok: np.ndarray) -> list[dict[str, Any]]:
    """Each parameter's binned success rate, spread and mutual information, ranked."""
    out: list[dict[str, Any]] = []
    for name, v in values.items():
        v = np.asarray(v, dtype=float)
        applies = np.isfinite(v)  # NaN: the parameter sets nothing in that flight
        if not applies.any():
            continue
        ids, ranges = _bins(v[applies])
        okp = ok[applies]
        bins: list[dict[str, Any]] = []
        for b, (lo, hi) in enumerate(ranges):
            sel = ids == b
            n, k = int(sel.sum()), int(okp[sel].sum())
            bins.append({"lo": lo, "hi": hi, "n": n, "success_rate": k / n if n else None,
                         "ci95": list(wilson(k, n))})
        rates = [b["success_rate"] for b in bins if b["success_rate"] is not None]
        out.append({"parameter": name, "mutual_information_bits": mutual_information(ids, okp),
                    "spread": max(rates) - min(rates) if rates else 0.0, "bins": bins})
    out.sort(key=lambda s: (-s["mutual_information_bits"], -s["spread"], s["parameter"]))
    return out


def position_rmse(rows: Mapping[str, np.ndarray]) -> np.ndarray:
    r = np.sqrt(rows["rmse_x"] ** 2 + rows["rmse_y"] ** 2 + rows["rmse_z"] ** 2)
    return np.where(rows["bounded"] & np.isfinite(r), r, math.inf)


def worst_order(rows: Mapping[str, np.ndarray]) -> np.ndarray:
    """Row indices worst first: unbounded first, the earliest to leave the bound first; then
    the largest position RMSE; ties by sample."""
    pos = position_rmse(rows)
    bounded = rows["bounded"].astype(bool)
    return np.lexsort((rows["sample"], np.where(bounded, -np.nan_to_num(pos), rows["steps"]),
                       bounded))


def cell_keys(plan: Plan) -> list[tuple[str, str, str]]:
    return [(sc.name, c, cond.name) for sc in plan.scenarios for c in plan.spec.controllers
            for cond in plan.conditions]


def cells(plan: Plan, rows: Mapping[str, np.ndarray]) -> list[dict[str, Any]]:
    """One entry per (scenario, controller, condition), in the spec's order."""
    names = [p.name for p in plan.parameters]
    out = []
    for s, c, cond in cell_keys(plan):
        sel = (rows["scenario"] == s) & (rows["controller"] == c) & (rows["condition"] == cond)
        r = {k: v[sel] for k, v in rows.items()}
        n, ok = int(sel.sum()), r["success"].astype(bool)
        k = int(ok.sum())
        cell: dict[str, Any] = {"scenario": s, "controller": c, "condition": cond,
                                "flights": n, "successes": k,
                                "success_rate": k / n if n else None, "ci95": list(wilson(k, n)),
                                "bounded_rate": float(r["bounded"].mean()) if n else None}
        for key, col in (("rmse", "rmse_"), ("max_abs", "max_abs_")):
            vals = {a: np.where(r["bounded"], r[col + a], math.inf) for a in AXES}
            cell[f"{key}_p50"] = {a: quantile(v, 0.5) for a, v in vals.items()}
            cell[f"{key}_p95"] = {a: quantile(v, 0.95) for a, v in vals.items()}
        cell["max_abs_max"] = {a: float(np.max(np.where(r["bounded"], r["max_abs_" + a],
                                                        math.inf))) if n else None
                               for a in AXES}
        pos = position_rmse(r)
        order = worst_order(r)[:WORST]
        cell["worst"] = [{"sample": int(r["sample"][i]), "bounded": bool(r["bounded"][i]),
                          "success": bool(ok[i]), "rmse_xyz": float(pos[i]),
                          "steps": int(r["steps"][i]),
                          "parameters": {p: float(r[p][i]) for p in names}} for i in order]
        cell["sensitivity"] = sensitivity({p: r[p] for p in names}, ok) if n else []
        out.append(cell)
    return out


def summary(plan: Plan, rows: Mapping[str, np.ndarray], wall_s: float,
            workers: int) -> dict[str, Any]:
    """The ``summary.json`` / ``--json`` object."""
    return {"samples": plan.spec.samples, "vehicle_steps": int(np.sum(rows["steps"])),
            "wall_s": wall_s, "workers": workers, "cells": cells(plan, rows)}


def length(v: float | None) -> str:
    if v is None or not math.isfinite(v):
        return "∞"
    return f"{1e3 * v:.3g} mm" if abs(v) < 1 else f"{v:.3g} m"


def xyz(v: Mapping[str, float | None]) -> str:
    """x / y / z lengths."""
    return " / ".join(length(v[a]) for a in "xyz")


def percent(v: float | None) -> str:
    return "—" if v is None else f"{100 * v:.1f} %"


def _dist(plan: Plan) -> list[str]:
    out = []
    for p in plan.parameters:
        a = ", ".join(f"{x:g}" for x in p.args)
        what = (f"{p.dist}({a}) × nominal" if p.relative else f"{p.dist}({a})")
        out.append(f"- `{p.name}`: {what}")
    return out


def values_text(plan: Plan, values: Mapping[str, float | None]) -> str:
    """``name = value`` of a sample's parameters; a relative form's factor as ``×f``."""
    rel = {p.name: p.relative for p in plan.parameters}
    return ", ".join(f"{k} = {'×' if rel.get(k) else ''}{v:.4g}" for k, v in values.items()
                     if v is not None)


def markdown(plan: Plan, obj: dict[str, Any], figures: Sequence[str], answers: str) -> str:
    """``report.md``: the header, ``answers`` (:func:`.answers.markdown`), then per cell."""
    spec = plan.spec
    flights = sum(c["flights"] for c in obj["cells"])
    lim = spec.tolerance.limits()
    tol = ", ".join(f"RMSE {k} ≤ {v:g}" for k, v in lim.items()) or "none (bounded only)"
    lines = [f"# Campaign {spec.name}: {obj['samples']} samples, {flights} flights", "",
             spec.description.strip(), "",
             f"{obj['vehicle_steps']:,} vehicle-steps in {obj['wall_s']:.0f} s on "
             f"{obj['workers']} workers (this invocation). Seed {spec.seed}; sample i flies "
             f"scenario i mod {len(plan.scenarios)} ({', '.join(s.name for s in plan.scenarios)})"
             f" with every controller under every condition on the same draw (paired). "
             f"Actuator {spec.actuator}, Euler rates {spec.euler_rates}.", "",
             f"Success: the flight stays bounded (finite, |position error| ≤ 10 m) and {tol}. "
             "95 % intervals: Wilson. Quantiles over the cell's flights; an unbounded flight "
             "counts as ∞.", "", "Parameters:", *_dist(plan), "", answers, "",
             "## Success rate", "",
             "| scenario | controller | condition | flights | success | 95 % CI | RMSE x / y / z "
             "p50 | RMSE x / y / z p95 | max \\|e\\| x / y / z p95 | most influential |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for c in obj["cells"]:
        p50, p95, mx = c["rmse_p50"], c["rmse_p95"], c["max_abs_p95"]
        top = c["sensitivity"][0] if c["sensitivity"] else None
        infl = ("—" if top is None or top["mutual_information_bits"] <= 0 else
                f"`{top['parameter']}` ({top['mutual_information_bits']:.3f} bit)")
        lines.append(
            f"| {c['scenario']} | {c['controller']} | {c['condition']} | {c['flights']} | "
            f"{percent(c['success_rate'])} | {percent(c['ci95'][0])} – {percent(c['ci95'][1])}"
            f" | {xyz(p50)} | {xyz(p95)} | {xyz(mx)} | {infl} |")
    lines += ["", "## Sensitivity of failure", "",
              "Per cell, parameters ranked by the mutual information between the parameter's "
              "bin and success (bits), with the spread of the binned success rate.", ""]
    for c in obj["cells"]:
        ranked = [s for s in c["sensitivity"] if s["mutual_information_bits"] > 0][:4]
        if not ranked:
            continue
        lines.append(f"- **{c['scenario']} {c['controller']} {c['condition']}**: " + "; ".join(
            f"`{s['parameter']}` {s['mutual_information_bits']:.3f} bit, spread "
            f"{100 * s['spread']:.0f} %" for s in ranked))
    lines += ["", "## Worst samples", "",
              "Per cell: the flights that left the bound, earliest first, then the largest "
              "position RMSE; with the parameters.", ""]
    for c in obj["cells"]:
        lines.append(f"### {c['scenario']} {c['controller']} {c['condition']}")
        lines.append("")
        for w in c["worst"][:3]:
            ps = values_text(plan, w["parameters"])
            state = (f"unbounded after {w['steps']} steps" if not w["bounded"]
                     else f"RMSE {length(w['rmse_xyz'])}")
            lines.append(f"- sample {w['sample']}: {state}" + (f" ({ps})" if ps else ""))
        lines.append("")
    if figures:
        lines += ["## Figures", "", *(f"- [{f}]({f})" for f in figures), ""]
    return "\n".join(lines)
