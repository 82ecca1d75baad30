"""A shadow flight in ``smc-log report`` (``smc-offboard --shadow``, issue 24 item 3): the law's
would-be commands beside the autopilot's, and the go / no-go the flight wrote.

The flight leaves them beside its ``flight.tlog``: metrics.json ``shadow`` (the summary: GO /
NO-GO and the reason, the share of steps saturated, the RMS and max difference per axis) and
history.npz's ``law_*`` / ``ap_*`` columns on ``shadow_t_s``. They are read when the log is
read (before the report writes into its directory, which may be the flight's).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from smc_offboard.analysis import plots

#: The axes compared: the law's attitude reference and thrust, its would-be body rates (FLU).
AXES = (("phi", "roll [rad]"), ("theta", "pitch [rad]"), ("thrust", "thrust [0..1]"),
        ("p", "p [rad/s]"), ("q", "q [rad/s]"), ("r", "r [rad/s]"))


def read_shadow(log: Path) -> dict[str, Any] | None:
    """``{"summary": ..., "columns": ...}`` of the shadow flight whose log is ``log``, or None
    (no metrics.json with ``shadow`` beside it)."""
    metrics, history = log.parent / "metrics.json", log.parent / "history.npz"
    try:
        summary = json.loads(metrics.read_text()).get("shadow")
    except (OSError, ValueError, AttributeError):
        return None
    if not isinstance(summary, dict) or "go" not in summary:
        return None
    columns: dict[str, np.ndarray] = {}
    try:
        with np.load(history) as f:
            columns = {k: f[k] for k in f.files if k.startswith(("law_", "ap_", "shadow_t"))}
    except (OSError, ValueError):
        pass
    return {"summary": summary, "columns": columns}


def shadow_lines(summary: dict[str, Any]) -> list[str]:
    """The go / no-go line and the per-axis difference, for summary.txt."""
    lines = [str(summary.get("line", "")),
             f"  the law's setpoint clipped on {100 * summary['saturated_fraction']:.1f} % of "
             f"{summary['steps']} steps; max tilt {_f(summary.get('max_tilt_deg'), 1)} deg, max "
             f"|body rate| {_f(summary.get('max_body_rate_deg_s'), 0)} deg/s",
             "  law - autopilot (ATTITUDE_TARGET):   RMS        max"]
    for axis, label in AXES:
        d = summary["difference"].get(axis, {})
        lines.append(f"    {label:<18} {_f(d.get('rms')):>10} {_f(d.get('max')):>10}")
    return lines


def _f(v: Any, digits: int = 4) -> str:
    return "n/a" if v is None else f"{v:.{digits}f}"


def shadow_figure(columns: dict[str, np.ndarray], path: Path, title: str) -> Path | None:
    """One panel per axis: the law's would-be value and the autopilot's."""
    t = columns.get("shadow_t_s")
    if t is None or len(t) < 2:
        return None
    panels = [(label, [("law (would-be)", t, columns[f"law_{a}"]),
                       ("autopilot (ATTITUDE_TARGET)", t, columns[f"ap_{a}"])])
              for a, label in AXES if f"law_{a}" in columns and f"ap_{a}" in columns]
    return plots.series_figure(panels, path, title)


__all__ = ["AXES", "read_shadow", "shadow_figure", "shadow_lines"]
