"""The paper's figures (Figs. 2-12) from time histories, with matplotlib's headless Agg backend.

Per run: ``trajectory_3d.png`` (Figs. 2, 7, 8, 10), ``sliding.png`` (Figs. 3, 11),
``errors.png`` (Figs. 4, 9), ``error_rates.png`` (Fig. 5), ``controls.png`` (Figs. 6, 12).
:func:`comparison_figures` overlays several runs in the same five figures.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from smc_offboard.analysis.metrics import tracking_errors  # noqa: E402

History = Mapping[str, np.ndarray]

_CHANNEL_LABELS = {"z": ("z", "m"), "phi": (r"\phi", "rad"), "theta": (r"\theta", "rad"),
                   "psi": (r"\psi", "rad")}
_COMMANDS = (("thrust_n", "T", "N"), ("tau_x_nm", r"\tau_x", "N m"),
             ("tau_y_nm", r"\tau_y", "N m"), ("tau_z_nm", r"\tau_z", "N m"))


def _has(h: History, *cols: str) -> bool:
    return all(c in h and len(h[c]) > 0 and np.any(np.isfinite(h[c])) for c in cols)


def _grid(title: str, n: int) -> tuple[plt.Figure, np.ndarray]:
    rows = (n + 1) // 2
    fig, axes = plt.subplots(rows, 2, figsize=(11, 2.6 * rows + 0.6), sharex=True,
                             squeeze=False)
    fig.suptitle(title)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    return fig, axes.ravel()


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


#: Overlaid runs stay visible: each later run is drawn thinner, dashed and on top.
_STYLES = (("-", 1.6, 0.9), ("--", 1.2, 0.9), ("-.", 1.0, 0.95), (":", 1.0, 1.0))


def _style(i: int) -> dict[str, object]:
    ls, lw, alpha = _STYLES[i % len(_STYLES)]
    return {"ls": ls, "lw": lw if i < len(_STYLES) else 0.8, "alpha": alpha, "zorder": 2 + i}


def _legend(fig: plt.Figure, axes: Iterable[plt.Axes]) -> None:
    """One legend per figure, above the panels (off the data)."""
    seen: dict[str, object] = {}
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            seen.setdefault(lab, h)
    if seen:
        fig.legend(list(seen.values()), list(seen), loc="upper center",  # type: ignore[call-overload]
                   ncol=min(5, len(seen)), fontsize=8, bbox_to_anchor=(0.5, 0.965),
                   frameon=False)


def _save_legend(fig: plt.Figure, axes: Iterable[plt.Axes], path: Path) -> Path:
    _legend(fig, axes)
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _trajectory(runs: Sequence[tuple[str, History]], title: str, path: Path) -> Path:
    fig = plt.figure(figsize=(8, 7))
    ax = fig.add_subplot(projection="3d")
    first = runs[0][1]
    if _has(first, "x_ref", "y_ref", "z_ref"):
        ax.plot(first["x_ref"], first["y_ref"], first["z_ref"], "k--", lw=1.2, label="reference")
    for i, (label, h) in enumerate(runs):
        ax.plot(h["x"], h["y"], h["z"], label=label, **_style(i))  # type: ignore[arg-type]
    ax.set_xlabel("x (East) [m]")
    ax.set_ylabel("y (North) [m]")
    ax.set_zlabel("z (Up) [m]")
    fig.suptitle(title)
    return _save_legend(fig, [ax], path)


def _channels(runs: Sequence[tuple[str, History]], prefix: str, sym: str, title: str,
              path: Path, rate: bool = False) -> Path | None:
    names = [c for c in _CHANNEL_LABELS if any(_has(h, f"{prefix}_{c}") for _, h in runs)]
    if not names:
        return None
    fig, axes = _grid(title, len(names))
    for ax, c in zip(axes, names, strict=False):
        var, unit = _CHANNEL_LABELS[c]
        for i, (label, h) in enumerate(runs):
            if _has(h, f"{prefix}_{c}"):
                ax.plot(h["t_s"], h[f"{prefix}_{c}"], label=label,
                        **_style(i))  # type: ignore[arg-type]
        # sigma = e' + c sig(e) has the units of e' (m/s for z, rad/s for the angles)
        unit = f"{unit}/s" if rate or prefix == "sigma" else unit
        ax.set_ylabel(f"${sym}_{{{var}}}$ [{unit}]")
        ax.grid(alpha=0.3)
    for ax in axes[len(names):]:
        ax.set_visible(False)
    return _save_legend(fig, axes, path)


def _errors(runs: Sequence[tuple[str, History]], title: str, path: Path) -> Path:
    panels = [("x", "e_x", "m"), ("y", "e_y", "m"), ("z", "e_z", "m"), ("psi", r"e_\psi", "rad")]
    extra = [(c, f"e_{{\\{c}}}", "rad") for c in ("phi", "theta")
             if any(_has(h, f"e_{c}") for _, h in runs)]
    fig, axes = _grid(title, len(panels) + len(extra))
    for ax, (key, sym, unit) in zip(axes, panels + extra, strict=False):
        for i, (label, h) in enumerate(runs):
            e = tracking_errors(h)[key] if key in ("x", "y", "z", "psi") else h[f"e_{key}"]
            ax.plot(h["t_s"], e, label=label, **_style(i))  # type: ignore[arg-type]
        ax.set_ylabel(f"${sym}$ [{unit}]")
        ax.grid(alpha=0.3)
    for ax in axes[len(panels) + len(extra):]:
        ax.set_visible(False)
    return _save_legend(fig, axes, path)


def _controls(runs: Sequence[tuple[str, History]], title: str, path: Path,
              thrust_max_n: float | None) -> Path:
    """Commands as the controller asked for them and, where recorded, as the rotors gave them
    (``thrust_applied_n``); the thrust panel shades the actuator's 0..T_max band."""
    fig, axes = _grid(title, 4)
    for ax, (col, sym, unit) in zip(axes, _COMMANDS, strict=True):
        for i, (label, h) in enumerate(runs):
            if _has(h, col):  # dense (chattering) commands: see-through, so none hides another
                ax.plot(h["t_s"], h[col], label=f"{label} commanded",
                        **{**_style(i), "alpha": 0.55 if len(runs) > 1 else 0.9})  # type: ignore[arg-type]
        if col == "thrust_n":
            for i, (label, h) in enumerate(runs):
                if _has(h, "thrust_applied_n"):
                    ax.plot(h["t_s"], h["thrust_applied_n"], color="k", lw=0.9,
                            ls=_STYLES[i % len(_STYLES)][0], label=f"{label} applied",
                            zorder=10)
            if thrust_max_n is not None and math.isfinite(thrust_max_n):
                ax.axhspan(0.0, thrust_max_n, color="tab:green", alpha=0.15, lw=0,
                           label=f"actuator 0..{thrust_max_n:.1f} N")
                lo, hi = ax.get_ylim()
                if max(-lo, hi) > 3.0 * thrust_max_n:  # linear inside the band, log beyond
                    ax.set_yscale("symlog", linthresh=thrust_max_n)
        ax.set_ylabel(f"${sym}$ [{unit}]")
        ax.grid(alpha=0.3)
    return _save_legend(fig, axes, path)


def comparison_figures(runs: Sequence[tuple[str, History]], out_dir: Path,
                       title: str, thrust_max_n: float | None = None) -> list[Path]:
    """The five figures for one or more labelled runs; returns the files written."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = [_trajectory(runs, f"Trajectory tracking — {title}", out_dir / "trajectory_3d.png"),
               _errors(runs, f"Tracking errors — {title}", out_dir / "errors.png"),
               _controls(runs, f"Control signals — {title}", out_dir / "controls.png",
                         thrust_max_n)]
    for prefix, sym, name, fig_title, rate in (
            ("sigma", r"\sigma", "sliding", "Sliding variables", False),
            ("edot", r"\dot e", "error_rates", "First derivatives of the tracking errors", True)):
        p = _channels(runs, prefix, sym, f"{fig_title} — {title}", out_dir / f"{name}.png", rate)
        if p is not None:
            written.append(p)
    return written


def run_figures(h: History, out_dir: Path, title: str, label: str,
                thrust_max_n: float | None = None) -> list[Path]:
    """The paper's figures for a single run."""
    return comparison_figures([(label, h)], out_dir, title, thrust_max_n)


# ------------------------------------------------------------------------- flight-log figures
Curve = tuple[str, np.ndarray, np.ndarray]  # label, t, y


def series_figure(panels: Sequence[tuple[str, Sequence[Curve]]], path: Path,
                  title: str) -> Path | None:
    """One panel per (label, curves), stacked in one column with the label as the panel's
    title (long message names never overlap or clip); panels without a finite sample are left
    out, and so is the figure when none is left. One legend per panel with several curves."""
    panels = [(lab, [c for c in curves if len(c[2]) and np.any(np.isfinite(c[2]))])
              for lab, curves in panels]
    panels = [(lab, curves) for lab, curves in panels if curves]
    if not panels:
        return None
    fig, axes = plt.subplots(len(panels), 1, figsize=(11, 2.1 * len(panels) + 0.8),
                             sharex=True, squeeze=False)
    fig.suptitle(title)
    for ax, (label, curves) in zip(axes[:, 0], panels, strict=True):
        for name, t, y in curves:
            ax.plot(t, y, lw=0.7, label=name)
        ax.set_title(label, fontsize=9, loc="left")
        ax.grid(alpha=0.3)
        if len(curves) > 1:
            ax.legend(fontsize=7, ncol=min(4, len(curves)), loc="upper right")
    axes[-1, 0].set_xlabel("t [s]")
    return _save(fig, path)


def mode_timeline_figure(modes: Sequence[tuple[float, float, str]],
                         armed: Sequence[tuple[float, float]], path: Path, title: str,
                         altitude: tuple[np.ndarray, np.ndarray] | None = None) -> Path:
    """Flight modes as coloured bars, armed intervals shaded, altitude (z up) on top."""
    fig, (ax_z, ax_m) = plt.subplots(2, 1, figsize=(11, 4.6), sharex=True,
                                     gridspec_kw={"height_ratios": [2, 1]})
    fig.suptitle(title)
    for t0, t1 in armed:
        ax_z.axvspan(t0, t1, color="tab:red", alpha=0.12, lw=0)
    if altitude is not None and np.any(np.isfinite(altitude[1])):
        ax_z.plot(altitude[0], altitude[1], lw=0.8, color="k")
    ax_z.set_ylabel("z (Up) [m]\n(armed shaded)")
    ax_z.grid(alpha=0.3)
    names = list(dict.fromkeys(m for _, _, m in modes))
    colours = plt.get_cmap("tab10")
    for t0, t1, m in modes:
        ax_m.broken_barh([(t0, t1 - t0)], (0, 1), color=colours(names.index(m) % 10))
    ax_m.set_yticks([])
    ax_m.set_xlabel("t [s]")
    handles = [plt.Rectangle((0, 0), 1, 1, color=colours(i % 10)) for i in range(len(names))]
    if names:
        ax_m.legend(handles, names, fontsize=8, ncol=min(6, len(names)), loc="upper center",
                    bbox_to_anchor=(0.5, -0.45))
    return _save(fig, path)


# ------------------------------------------------------------------------------ bench figures
def bench_figures(cells: Sequence[Mapping[str, object]], records: Sequence[Mapping[str, object]],
                  out_dir: Path, psd_scenario: str | None = None) -> list[Path]:
    """``rmse_bars.png`` (position RMSE per controller, per scenario, one panel per condition,
    the seeds' range as whiskers) and ``command_psd.png`` (thrust and tau_x PSDs of
    ``psd_scenario``'s first seed, one row per condition; default the first scenario)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    conds = list(dict.fromkeys(str(c["conditions"]) for c in cells))
    scen = list(dict.fromkeys(str(c["scenario"]) for c in cells))
    psd_scenario = psd_scenario or scen[0]
    ctrls = list(dict.fromkeys(str(c["controller"]) for c in cells))
    colours = plt.get_cmap("tab10")
    fig, axes = plt.subplots(1, len(conds), figsize=(3.6 * len(conds) + 1.5, 4.2),
                             squeeze=False, sharey=True)
    width = 0.8 / max(1, len(ctrls))
    index = {(c["scenario"], c["controller"], c["conditions"]): c for c in cells}
    for ax, cond in zip(axes[0], conds, strict=True):
        for j, ctrl in enumerate(ctrls):
            xs, ys, lo, hi = [], [], [], []
            for i, s in enumerate(scen):
                c = index.get((s, ctrl, cond))
                if c is None or "rmse" not in c:
                    continue
                rng = c["rmse_xyz_range"]
                # the seeds' mean of |(x, y, z)|, inside their range (the norm of the per-axis
                # means can lie below every seed's norm when the seeds err on different axes)
                runs: Sequence[Mapping[str, Any]] = c["runs"]  # type: ignore[assignment]
                v = float(np.mean([math.sqrt(m["rmse"]["x"] ** 2 + m["rmse"]["y"] ** 2
                                             + m["rmse"]["z"] ** 2) for m in runs]))
                xs.append(i + (j - (len(ctrls) - 1) / 2) * width)
                ys.append(v)
                lo.append(v - rng[0])  # type: ignore[index]
                hi.append(rng[1] - v)  # type: ignore[index]
            ax.bar(xs, ys, width, color=colours(j % 10), label=ctrl,
                   yerr=[lo, hi], capsize=2, error_kw={"lw": 0.8})
        ax.set_yscale("log")
        ax.set_xticks(range(len(scen)), scen)
        ax.set_title(cond)
        ax.grid(alpha=0.3, axis="y", which="both")
    axes[0][0].set_ylabel("position RMSE |(x, y, z)| [m] (log)")
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="center right", fontsize=8)
    fig.suptitle("Tracking on the true state, mean over seeds (whiskers: seed range)")
    fig.tight_layout(rect=(0, 0, 0.86, 1))
    written = [out_dir / "rmse_bars.png"]
    fig.savefig(written[0], dpi=110)
    plt.close(fig)

    first: dict[tuple[str, str], Mapping[str, object]] = {}
    for r in records:
        if r["scenario"] == psd_scenario and r.get("psd"):
            first.setdefault((str(r["condition"]), str(r["controller"])), r)
    if first:
        fig, axes = plt.subplots(len(conds), 2, figsize=(11, 2.6 * len(conds) + 0.8),
                                 squeeze=False, sharex=True)
        for row, cond in zip(axes, conds, strict=True):
            for k, (name, unit) in enumerate((("thrust", "N²/Hz"), ("tau_x", "(N m)²/Hz"))):
                ax = row[k]
                for j, ctrl in enumerate(ctrls):
                    rec = first.get((cond, ctrl))
                    if rec is None:
                        continue
                    f = np.asarray(rec["psd_f_hz"])
                    p = np.asarray(rec["psd"][name])  # type: ignore[index]
                    ax.loglog(f[1:], p[1:] + 1e-30, lw=0.8, color=colours(j % 10), label=ctrl,
                              alpha=0.85)
                ax.axvspan(20.0, float(f[-1]), color="k", alpha=0.06, lw=0)
                ax.set_ylabel(f"{cond}\n{name} [{unit}]")
                ax.grid(alpha=0.3, which="both")
        for ax in axes[-1]:
            ax.set_xlabel("f [Hz] (shaded: > 20 Hz, the chattering band)")
        handles, labels = axes[0][0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="upper right", fontsize=8, ncol=len(ctrls))
        fig.suptitle(f"Command PSDs, {psd_scenario}, first seed")
        fig.tight_layout(rect=(0, 0, 1, 0.95))
        written.append(out_dir / "command_psd.png")
        fig.savefig(written[-1], dpi=110)
        plt.close(fig)
    return written
