"""Tracking and control-effort metrics, one definition for every tool (sim, offboard, logs).

JSON keys (a contract): ``scenario``, ``controller``, ``duration_s``, ``rmse``, ``iae`` and
``settle_s`` per output {x, y, z, psi}, ``chattering`` per command {thrust, tau_x, tau_y, tau_z},
``thrust_n`` {min, max}, ``saturated_fraction``, ``wall_s``.

* RMSE and IAE use the trapezoidal rule over time (IAE = integral of |e| dt, RMSE =
  sqrt(integral of e^2 dt / duration)), so that unevenly sampled telemetry is weighted by time.
* ``settle_s``: the time from the start after which |e| stays below 0.01 m (0.01 rad for psi);
  ``null`` if the last sample is still outside.
* ``chattering``: total variation of the command divided by the duration (N/s, N m/s).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

SETTLE_TOL = {"x": 0.01, "y": 0.01, "z": 0.01, "psi": 0.01}
OUTPUTS = ("x", "y", "z", "psi")
COMMANDS = {"thrust": "thrust_n", "tau_x": "tau_x_nm", "tau_y": "tau_y_nm", "tau_z": "tau_z_nm"}


def wrap_pi(a: np.ndarray) -> np.ndarray:
    return np.angle(np.exp(1j * a))


def tracking_errors(h: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """e = output - reference for x, y, z and (wrapped) psi."""
    return {"x": h["x"] - h["x_ref"], "y": h["y"] - h["y_ref"], "z": h["z"] - h["z_ref"],
            "psi": wrap_pi(h["psi"] - h["psi_ref"])}


def _integral(t: np.ndarray, y: np.ndarray) -> float:
    if len(t) < 2:
        return 0.0
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def settle_time(t: np.ndarray, e: np.ndarray, tol: float) -> float | None:
    """Time from t[0] after which |e| < tol for good; None if it never settles."""
    outside = np.flatnonzero(~(np.abs(e) < tol))
    if len(outside) == 0:
        return 0.0
    last = outside[-1]
    if last == len(e) - 1:
        return None
    return float(t[last + 1] - t[0])


def total_variation_rate(t: np.ndarray, u: np.ndarray) -> float:
    duration = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    return float(np.sum(np.abs(np.diff(u))) / duration) if duration > 0 else 0.0


def compute_metrics(h: Mapping[str, np.ndarray], scenario: str, controller: str,
                    wall_s: float | None = None) -> dict[str, Any]:
    """The metrics JSON object of a time history with :mod:`smc_offboard.core.history` columns."""
    t = np.asarray(h["t_s"], dtype=float)
    if len(t) < 2:
        raise ValueError("a time history needs at least two samples")
    duration = float(t[-1] - t[0])
    errors = tracking_errors(h)
    out: dict[str, Any] = {"scenario": scenario, "controller": controller,
                           "duration_s": duration}
    out["rmse"] = {k: float(np.sqrt(_integral(t, errors[k] ** 2) / duration)) for k in OUTPUTS}
    out["iae"] = {k: _integral(t, np.abs(errors[k])) for k in OUTPUTS}
    out["settle_s"] = {k: settle_time(t, errors[k], SETTLE_TOL[k]) for k in OUTPUTS}
    out["chattering"] = {k: total_variation_rate(t, h[col]) for k, col in COMMANDS.items()}
    out["thrust_n"] = {"min": float(np.min(h["thrust_n"])), "max": float(np.max(h["thrust_n"]))}
    out["saturated_fraction"] = float(np.mean(h["saturated"])) if "saturated" in h else None
    out["wall_s"] = wall_s
    return out
