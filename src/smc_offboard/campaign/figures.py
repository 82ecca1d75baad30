"""Campaign figures (matplotlib Agg): success rate against each parameter, RMSE violins per
controller, and the two most influential parameters of each cell coloured by outcome."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from smc_offboard.campaign.report import position_rmse  # noqa: E402


def _scale(set_scale: Any, values: Any) -> None:
    """A log axis for a parameter spanning a decade or more (a control rate, a noise level)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if len(v) and v.min() > 0 and v.max() >= 10 * v.min():
        set_scale("log")


def _save(fig: Any, path: Path) -> str:
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path.name


def _groups(cells: Sequence[Mapping[str, Any]]) -> dict[tuple[str, str], list[Mapping[str, Any]]]:
    out: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for c in cells:
        out.setdefault((c["scenario"], c["condition"]), []).append(c)
    return out


def success_curves(cells: Sequence[Mapping[str, Any]], out: Path) -> list[str]:
    """``success_SCENARIO_CONDITION.png``: a panel per parameter, a curve per controller (the
    binned success rate with its Wilson interval)."""
    files = []
    for (s, cond), group in _groups(cells).items():
        params = [p["parameter"] for p in group[0]["sensitivity"]]
        if not params:
            continue
        params.sort()
        cols = min(3, len(params))
        rows = math.ceil(len(params) / cols)
        fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.0 * rows + 0.8),
                                 squeeze=False)
        fig.suptitle(f"{s}, {cond}: success rate against each parameter (95 % Wilson)")
        for ax, name in zip(axes.ravel(), params, strict=False):
            for c in group:
                sens = next(p for p in c["sensitivity"] if p["parameter"] == name)
                bins = [b for b in sens["bins"] if b["n"]]
                x = [0.5 * (b["lo"] + b["hi"]) for b in bins]
                y = [b["success_rate"] for b in bins]
                lo = [max(0.0, b["success_rate"] - b["ci95"][0]) for b in bins]  # rounding
                hi = [max(0.0, b["ci95"][1] - b["success_rate"]) for b in bins]
                ax.errorbar(x, y, yerr=[lo, hi], marker="o", ms=3, capsize=2,
                            label=c["controller"])
                _scale(ax.set_xscale, x)
            ax.set_xlabel(name, fontsize=8)
            ax.set_ylim(-0.05, 1.05)
            ax.set_ylabel("success")
            ax.grid(alpha=0.3)
        for ax in axes.ravel()[len(params):]:
            ax.set_visible(False)
        handles, labels = axes.ravel()[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="upper right", fontsize=8, ncols=len(group))
        files.append(_save(fig, out / f"success_{s}_{cond}.png"))
    return files


def rmse_violins(cells: Sequence[Mapping[str, Any]], rows: Mapping[str, np.ndarray],
                 out: Path) -> list[str]:
    """``rmse_violins.png``: log10 of the position RMSE of the bounded flights, a panel per
    (scenario, condition), a violin per controller."""
    groups = _groups(cells)
    pos = position_rmse(rows)
    fig, axes = plt.subplots(1, len(groups), figsize=(4.0 * len(groups) + 0.5, 3.8),
                             squeeze=False)
    for ax, ((s, cond), group) in zip(axes.ravel(), groups.items(), strict=True):
        data, labels = [], []
        for c in group:
            sel = ((rows["scenario"] == s) & (rows["controller"] == c["controller"])
                   & (rows["condition"] == cond) & np.isfinite(pos) & (pos > 0))
            unbounded = c["flights"] - int(np.sum(rows["bounded"][
                (rows["scenario"] == s) & (rows["controller"] == c["controller"])
                & (rows["condition"] == cond)]))
            data.append(np.log10(pos[sel]) if sel.any() else np.array([np.nan]))
            labels.append(c["controller"] + (f"\n{unbounded} unbounded" if unbounded else ""))
        ok = [i for i, d in enumerate(data) if np.isfinite(d).any()]
        if ok:
            ax.violinplot([data[i] for i in ok], positions=[i + 1 for i in ok],
                          showmedians=True)
        ax.set_xticks(range(1, len(labels) + 1), labels, fontsize=8)
        ax.set_title(f"{s}, {cond}", fontsize=10)
        ax.set_ylabel("log10 position RMSE [m]")
        ax.grid(alpha=0.3, axis="y")
    fig.suptitle("Position RMSE of the bounded flights")
    return [_save(fig, out / "rmse_violins.png")]


def top_scatter(cells: Sequence[Mapping[str, Any]], rows: Mapping[str, np.ndarray],
                out: Path) -> list[str]:
    """``scatter_CONDITION.png``: per cell (rows: scenarios, columns: controllers) its two
    most influential parameters, success green, failure red."""
    files = []
    for cond in dict.fromkeys(c["condition"] for c in cells):
        group = [c for c in cells if c["condition"] == cond and len(c["sensitivity"]) >= 2]
        if not group:
            continue
        scen = list(dict.fromkeys(c["scenario"] for c in group))
        ctrls = list(dict.fromkeys(c["controller"] for c in group))
        fig, axes = plt.subplots(len(scen), len(ctrls), figsize=(3.6 * len(ctrls),
                                                                 3.2 * len(scen) + 0.6),
                                 squeeze=False)
        fig.suptitle(f"{cond}: the two most influential parameters (green: success, red: "
                     "failure)")
        for ax in axes.ravel():
            ax.set_visible(False)
        for c in group:
            ax = axes[scen.index(c["scenario"]), ctrls.index(c["controller"])]
            ax.set_visible(True)
            a, b = (p["parameter"] for p in c["sensitivity"][:2])
            sel = ((rows["scenario"] == c["scenario"]) & (rows["controller"] == c["controller"])
                   & (rows["condition"] == cond))
            ok = rows["success"][sel].astype(bool)
            x, y = rows[a][sel], rows[b][sel]
            ax.scatter(x[ok], y[ok], s=4, c="tab:green", alpha=0.5, lw=0)
            ax.scatter(x[~ok], y[~ok], s=6, c="tab:red", alpha=0.8, lw=0)
            _scale(ax.set_xscale, x)
            _scale(ax.set_yscale, y)
            ax.set_xlabel(a, fontsize=8)
            ax.set_ylabel(b, fontsize=8)
            ax.set_title(f"{c['scenario']} {c['controller']}: "
                         f"{100 * (c['success_rate'] or 0):.1f} %", fontsize=9)
        files.append(_save(fig, out / f"scatter_{cond}.png"))
    return files


def campaign_figures(cells: Sequence[Mapping[str, Any]], rows: Mapping[str, np.ndarray],
                     out: Path) -> list[str]:
    """Every figure; the file names, for the report."""
    return (success_curves(cells, out) + rmse_violins(cells, rows, out)
            + top_scatter(cells, rows, out))
