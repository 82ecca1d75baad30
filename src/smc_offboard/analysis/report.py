"""Markdown tables of metrics objects (docs/results.md's reproduction tables, compare)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any


def _f(v: float | None, digits: int = 4) -> str:
    if v is None:
        return "never"
    return f"{v:.{digits}g}"


def metrics_table(rows: Sequence[dict[str, Any]]) -> str:
    """One Markdown row per metrics object."""
    head = ("| scenario | controller | actuator | RMSE x [m] | RMSE y [m] | RMSE z [m] | "
            "RMSE ψ [rad] | settle z [s] | settle ψ [s] | chatter T [N/s] | "
            "chatter τx [N·m/s] | T min..max [N] | saturated |")
    sep = "|" + "---|" * (head.count("|") - 1)
    lines = [head, sep]
    for m in rows:
        r, s, c = m["rmse"], m["settle_s"], m["chattering"]
        sat = m.get("saturated_fraction")
        lines.append(
            f"| {m['scenario']} | {m['controller']} | {m.get('actuator', '')} | {_f(r['x'])} | "
            f"{_f(r['y'])} | {_f(r['z'])} | {_f(r['psi'])} | {_f(s['z'], 3)} | "
            f"{_f(s['psi'], 3)} | {_f(c['thrust'])} | {_f(c['tau_x'])} | "
            f"{m['thrust_n']['min']:.1f}..{m['thrust_n']['max']:.1f} | "
            f"{'' if sat is None else f'{100 * sat:.1f} %'} |")
    return "\n".join(lines) + "\n"
