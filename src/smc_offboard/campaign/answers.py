"""What report.md answers first, from a campaign's rows (one per flight): the success rate per
controller and scenario, each controller's worst flight, the parameter that breaks each
controller, and the paired difference between controllers on the same draws.

* Success: per (controller, scenario) over every condition, with its Wilson 95 % interval.
* Worst flight: over all of a controller's flights, in the cells' order
  (:func:`.report.worst_order`: unbounded first, the earliest to leave the bound first; then
  the largest position RMSE).
* Breaking parameter: :func:`.report.sensitivity` over all of a controller's flights (every
  scenario and condition); its top parameter, if it tells success from failure at all (mutual
  information > 0), with its worst and best bins.
* Paired: for each pair of controllers, per (scenario, condition), the two flights of each
  sample. The one that succeeds where the other fails wins; of two that succeed, the one with
  the lower max-axis RMSE (max of RMSE x, y, z); equal: a tie. The difference of max-axis RMSE
  (first minus second) is summarised over the pairs in which both stay bounded.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from smc_offboard.campaign.report import (
    length,
    percent,
    position_rmse,
    quantile,
    sensitivity,
    values_text,
    wilson,
    worst_order,
    xyz,
)
from smc_offboard.campaign.spec import Plan

#: Quantiles of the paired difference.
DIFF_QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95)

Rows = Mapping[str, np.ndarray]


def max_axis_rmse(rows: Rows) -> np.ndarray:
    """max(RMSE x, y, z) per flight; infinite when the flight left the bound."""
    m = np.maximum(np.maximum(rows["rmse_x"], rows["rmse_y"]), rows["rmse_z"])
    return np.where(rows["bounded"].astype(bool), m, np.inf)


def _subset(rows: Rows, sel: np.ndarray) -> dict[str, np.ndarray]:
    return {k: v[sel] for k, v in rows.items()}


def success_by_scenario(plan: Plan, rows: Rows) -> list[dict[str, Any]]:
    """Per scenario, then controller (the spec's order): flights, successes, rate, ci95."""
    out = []
    for sc in plan.scenarios:
        for c in plan.spec.controllers:
            sel = (rows["scenario"] == sc.name) & (rows["controller"] == c)
            n, k = int(sel.sum()), int(rows["success"][sel].sum())
            out.append({"scenario": sc.name, "controller": c, "flights": n, "successes": k,
                        "success_rate": k / n if n else None, "ci95": list(wilson(k, n))})
    return out


def worst_flight(plan: Plan, rows: Rows, controller: str) -> dict[str, Any] | None:
    """The controller's worst flight: sample, scenario, condition, outcome, its parameters."""
    r = _subset(rows, rows["controller"] == controller)
    if not len(r["sample"]):
        return None
    i = int(worst_order(r)[0])
    return {"sample": int(r["sample"][i]), "scenario": str(r["scenario"][i]),
            "condition": str(r["condition"][i]), "bounded": bool(r["bounded"][i]),
            "success": bool(r["success"][i]), "steps": int(r["steps"][i]),
            "rmse": {a: float(r[f"rmse_{a}"][i]) for a in "xyz"},
            "rmse_xyz": float(position_rmse(r)[i]),
            "parameters": {p.name: float(r[p.name][i]) for p in plan.parameters}}


def breaking_parameter(plan: Plan, rows: Rows, controller: str) -> dict[str, Any] | None:
    """The top of the controller's sensitivity ranking, or None if no parameter tells its
    successes from its failures."""
    sel = rows["controller"] == controller
    ok = rows["success"][sel].astype(bool)
    ranked = sensitivity({p.name: rows[p.name][sel] for p in plan.parameters}, ok)
    if not ranked or ranked[0]["mutual_information_bits"] <= 0:
        return None
    top = ranked[0]
    bins = [b for b in top["bins"] if b["n"]]
    return {"parameter": top["parameter"], "mutual_information_bits":
            top["mutual_information_bits"],
            "worst_bin": min(bins, key=lambda b: b["success_rate"]),
            "best_bin": max(bins, key=lambda b: b["success_rate"]),
            "next": ranked[1]["parameter"] if len(ranked) > 1 else None,
            "next_bits": ranked[1]["mutual_information_bits"] if len(ranked) > 1 else None}


def _pairs(rows: Rows, sel_a: np.ndarray, sel_b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Row indices of the two controllers' flights of the same samples, aligned."""
    ia, ib = np.flatnonzero(sel_a), np.flatnonzero(sel_b)
    _, ja, jb = np.intersect1d(rows["sample"][ia], rows["sample"][ib], return_indices=True)
    return ia[ja], ib[jb]


def paired_cell(rows: Rows, sel_a: np.ndarray, sel_b: np.ndarray) -> dict[str, Any]:
    """Wins, ties, both failing and the max-axis RMSE difference (a - b) of paired flights."""
    ia, ib = _pairs(rows, sel_a, sel_b)
    m = max_axis_rmse(rows)
    ok = rows["success"].astype(bool)
    bounded = rows["bounded"].astype(bool)
    oka, okb, ma, mb = ok[ia], ok[ib], m[ia], m[ib]
    both_ok = oka & okb
    both_bounded = bounded[ia] & bounded[ib]
    diff = ma[both_bounded] - mb[both_bounded]
    return {"pairs": len(ia),
            "a_wins": int(np.sum((oka & ~okb) | (both_ok & (ma < mb)))),
            "b_wins": int(np.sum((okb & ~oka) | (both_ok & (mb < ma)))),
            "ties": int(np.sum(both_ok & (ma == mb))),
            "both_fail": int(np.sum(~oka & ~okb)),
            "both_bounded": int(both_bounded.sum()),
            "only_a_unbounded": int(np.sum(~bounded[ia] & bounded[ib])),
            "only_b_unbounded": int(np.sum(bounded[ia] & ~bounded[ib])),
            "diff_quantiles": {q: quantile(diff, q) for q in DIFF_QUANTILES},
            "a_lower_fraction": float(np.mean(diff < 0)) if len(diff) else None}


def paired(plan: Plan, rows: Rows) -> list[dict[str, Any]]:
    """:func:`paired_cell` per pair of controllers (the spec's order), scenario, condition."""
    out = []
    for a, b in itertools.combinations(plan.spec.controllers, 2):
        for sc in plan.scenarios:
            for cond in plan.conditions:
                same = (rows["scenario"] == sc.name) & (rows["condition"] == cond.name)
                cell = paired_cell(rows, same & (rows["controller"] == a),
                                   same & (rows["controller"] == b))
                out.append({"a": a, "b": b, "scenario": sc.name, "condition": cond.name,
                            **cell})
    return out


def _success_lines(plan: Plan, rows: Rows) -> list[str]:
    ctrls = plan.spec.controllers
    table = {(s["scenario"], s["controller"]): s for s in success_by_scenario(plan, rows)}
    lines = ["### Success rate per controller and scenario", "",
             "Success with its 95 % Wilson interval (flights), every condition together.", "",
             "| scenario | " + " | ".join(ctrls) + " |", "|---" * (len(ctrls) + 1) + "|"]
    for sc in plan.scenarios:
        cells = [table[(sc.name, c)] for c in ctrls]
        lines.append(f"| {sc.name} | " + " | ".join(
            f"{percent(s['success_rate'])} ({percent(s['ci95'][0])} – {percent(s['ci95'][1])}"
            f", {s['flights']})" for s in cells) + " |")
    return lines


def _worst_lines(plan: Plan, rows: Rows) -> list[str]:
    lines = ["### Worst case per controller", ""]
    for c in plan.spec.controllers:
        w = worst_flight(plan, rows, c)
        if w is None:
            continue
        state = (f"unbounded after {w['steps']:,} steps" if not w["bounded"] else
                 f"RMSE x / y / z {xyz(w['rmse'])} (|xyz| {length(w['rmse_xyz'])})")
        ps = values_text(plan, w["parameters"])
        lines.append(f"- **{c}**: sample {w['sample']} ({w['scenario']}, {w['condition']}): "
                     f"{state}" + (f"; {ps}" if ps else ""))
    return lines


def _bin(b: Mapping[str, Any]) -> str:
    where = f"{b['lo']:.4g}" if b["lo"] == b["hi"] else f"{b['lo']:.4g} – {b['hi']:.4g}"
    return f"{percent(b['success_rate'])} at {where} ({b['n']} flights)"


def _breaking_lines(plan: Plan, rows: Rows) -> list[str]:
    lines = ["### What breaks each controller", "",
             "The parameter whose bins tell a controller's successes from its failures best "
             "(mutual information, all its flights), its worst and its best bin.", ""]
    for c in plan.spec.controllers:
        b = breaking_parameter(plan, rows, c)
        if b is None:
            ok = rows["success"][rows["controller"] == c]
            what = "every flight succeeded" if ok.all() else (
                "every flight failed" if not ok.any() else "no parameter tells")
            lines.append(f"- **{c}**: nothing ({what})")
            continue
        nxt = (f"; next `{b['next']}` ({b['next_bits']:.3f} bit)" if b["next"] else "")
        lines.append(f"- **{c}**: `{b['parameter']}` ({b['mutual_information_bits']:.3f} bit): "
                     f"success {_bin(b['worst_bin'])} against {_bin(b['best_bin'])}{nxt}")
    return lines


def _paired_lines(plan: Plan, rows: Rows) -> list[str]:
    lines: list[str] = []
    for (a, b), group in itertools.groupby(paired(plan, rows), key=lambda p: (p["a"], p["b"])):
        qs = " / ".join(f"p{round(100 * q)}" for q in DIFF_QUANTILES)
        lines += [f"### Paired: {a} against {b} on the same draws", "",
                  f"Per sample both flights; a win: success where the other fails, or of two "
                  f"successes the lower max-axis RMSE (max of x, y, z). Δ = {a} − {b} "
                  f"(negative: {a} lower) over the pairs in which both stay bounded.", "",
                  f"| scenario | condition | pairs | {a} wins | {b} wins | ties | both fail | "
                  f"Δ max-axis RMSE {qs} | {a} lower | only {a} / only {b} unbounded |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for p in group:
            n = p["pairs"] or 1
            diff = " / ".join(_signed(p["diff_quantiles"][q]) for q in DIFF_QUANTILES)
            lines.append(
                f"| {p['scenario']} | {p['condition']} | {p['pairs']} | "
                f"{percent(p['a_wins'] / n)} | {percent(p['b_wins'] / n)} | "
                f"{percent(p['ties'] / n)} | {percent(p['both_fail'] / n)} | {diff} "
                f"({p['both_bounded']} pairs) | {percent(p['a_lower_fraction'])} | "
                f"{p['only_a_unbounded']} / {p['only_b_unbounded']} |")
        lines.append("")
    return lines


def _signed(v: float) -> str:
    if math.isnan(v):
        return "—"
    return "−" + length(-v) if v < 0 else length(v)


def markdown(plan: Plan, rows: Rows, commands: list[str]) -> str:
    """The answers section of report.md, with the commands that produced the rows."""
    lines = ["## Answers", "", "Produced by:", "", "```sh", *commands, "```", "",
             *_success_lines(plan, rows), "", *_worst_lines(plan, rows), "",
             *_breaking_lines(plan, rows), "", *_paired_lines(plan, rows)]
    return "\n".join(lines).rstrip()
