"""What ``smc-log identify`` writes: ``vehicle.yaml`` (the project's schema, each value with its
estimate, standard error and segment as a comment, loadable by :func:`core.params.load`),
``conditions.yaml`` (the estimate's noise and lag when the log has ground truth),
``identification.md`` and the fit figures (measured against predicted per axis)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from smc_offboard.core import params
from smc_offboard.identify.model import Identified, Value
from smc_offboard.identify.truth import tlog_truth
from smc_offboard.logs import estimate_error as ee
from smc_offboard.logs.estimate_logs import (
    NoGroundTruth,
    NoWindow,
    estimate_report,
    read_inputs,
)
from smc_offboard.logs.reader import RawLog

#: Estimates in identification.md: (name, unit, what it is).
ROWS = (("hover_fraction", "", "hover thrust fraction (collective at hover)"),
        ("hover_fraction_curve", "", "the same, from the quadratic thrust curve"),
        ("thrust_eff", "m/s^2", "specific force per unit collective (T_fs / m)"),
        ("thrust_curve_quadratic", "m/s^2", "quadratic term of the thrust curve"),
        ("torque_eff_x", "rad/s^2", "roll acceleration per unit torque (l b W^2 / I_xx)"),
        ("torque_eff_y", "rad/s^2", "pitch acceleration per unit torque (l b W^2 / I_yy)"),
        ("torque_eff_z", "rad/s^2", "yaw acceleration per unit torque (2 d W^2 / I_zz)"),
        ("tau", "s", "actuator time constant (first order)"),
        ("delay", "s", "actuator dead time (to the rate measurement)"),
        ("damping_x", "1/s", "roll rate damping k / I_xx"),
        ("damping_y", "1/s", "pitch rate damping k / I_yy"),
        ("damping_z", "1/s", "yaw rate damping k / I_zz"),
        ("drag_x", "1/s", "body x linear drag k / m"),
        ("drag_y", "1/s", "body y linear drag k / m"),
        ("drag_z", "1/s", "body z linear drag k / m"))


def _num(x: float) -> str:
    """``x`` to 6 digits as YAML reads a float back (``1.0e-07``: YAML 1.1 takes ``1e-07`` for a
    string)."""
    s = f"{x:.6g}"
    return s.replace("e", ".0e") if "e" in s and "." not in s else s


def _fmt(v: float | list[float]) -> str:
    if isinstance(v, list):
        return "[" + ", ".join(_num(x) for x in v) + "]"
    return _num(v)


def vehicle_yaml(values: dict[str, Value], log: Path) -> str:
    lines = [f"# Identified by smc-log identify from {log.name} (ENU world / FLU body, SI).",
             "# Each value: where it came from (estimate ± standard error [segment])."]
    lines += [f"{k}: {_fmt(v.value)}  # {v.comment}" for k, v in values.items()]
    return "\n".join(lines) + "\n"


def write_vehicle(out: Path, values: dict[str, Value], log: Path) -> Path:
    """``out/vehicle.yaml``, checked by the project's loader (ParamError if out of bounds)."""
    path = out / "vehicle.yaml"
    path.write_text(vehicle_yaml(values, log))
    params.load(path, params.VehicleParams)
    return path


def _lag(pairs: dict[str, ee.Pair], window: tuple[float, float], q: str) -> float | None:
    """The estimate's lag behind the truth (s) in quantity ``q`` (``att``, ``rate``; roll and
    pitch): the shift of the truth that fits it best, 0-100 ms by 1 ms."""
    if q not in pairs:
        return None
    t_est, est, t_tru, tru = pairs[q]
    grid = np.arange(window[0] + 0.1, window[1] - 0.1, 0.002)
    if len(grid) < 100:
        return None
    angle = q == "att"
    e = np.column_stack([ee.resample(grid, t_est, est[:, j], angle) for j in range(2)])
    best, lag = math.inf, 0.0
    for k in np.arange(0.0, 0.1, 0.001):
        tr = np.column_stack([ee.resample(grid - k, t_tru, tru[:, j], angle)
                              for j in range(2)])
        r = float(np.nanmean((e - tr) ** 2))
        if r < best:
            best, lag = r, float(k)
    return lag


def _from_truth(raw: RawLog) -> tuple[dict[str, Any], dict[str, ee.Pair], tuple[float, float],
                                       str] | None:
    """(schema values, pairs, window, what) from the log's ground truth, None without one."""
    if raw.format == "tlog":
        got = tlog_truth(raw)
        if got is None:
            return None
        pairs, window = got
        lag = _lag(pairs, window, "att") or 0.0
        # the noise and biases of an estimate that lags by ``lag``: against the truth delayed
        # by it (else the lag of a fast motion counts as noise)
        later = {q: (te, e, tt + lag, t) for q, (te, e, tt, t) in pairs.items()}
        measured = ee.measure(later, window)
        est = ee.schema_values({q: v[0] for q, v in measured.items()})
        return est, pairs, window, "HIL_STATE_QUATERNION (boot clock; noise and biases after " \
            "the lag)"
    try:
        inputs = read_inputs(raw.path)
        rep = estimate_report(inputs, "armed")
    except (NoGroundTruth, NoWindow, ValueError):
        return None
    span: list[float] = list(rep["window_s"])  # type: ignore[call-overload]
    return (dict(rep["conditions"]["estimate"]), inputs.pairs,  # type: ignore[index]
            (float(span[0]), float(span[1])), "the simulator's truth (smc-log estimate "
            "--segment armed)")


def conditions(raw: RawLog) -> tuple[dict[str, Any] | None, str]:
    """(the ``estimate:`` section, how it was measured), None without ground truth."""
    got = _from_truth(raw)
    if got is None:
        return None, "no ground truth in the log"
    est, pairs, window, what = got
    lag, rate_lag = (_lag(pairs, window, q) for q in ("att", "rate"))
    if lag is not None:
        est["lag_s"] = lag
    how = (f"the log's estimate against {what} over t {window[0]:.1f}-{window[1]:.1f} s; "
           "lag_s: the attitude's")
    if rate_lag is not None:
        how += f" (the body rates lag the truth by {1000 * rate_lag:.0f} ms)"
    return est, how


def write_conditions(out: Path, raw: RawLog) -> tuple[Path, str]:
    est, how = conditions(raw)
    log = raw.path
    lines = [f"# From smc-log identify {log.name}: {how}."]
    if est is None:
        lines += ["# No ground truth in the log: the estimate's noise and lag are not measured;",
                  "# these are the ideal conditions.",
                  "description: ideal (no ground truth in the identified log)"]
    else:
        lines += [f"description: the estimate of {log.name} against its ground truth",
                  "estimate:"]
        lines += [f"  {k}: {_fmt(list(v) if isinstance(v, (list, tuple)) else float(v))}"
                  for k, v in est.items()]
    path = out / "conditions.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path, how


def figures(out: Path, idf: Identified, dt: float) -> list[Path]:
    """One PNG per fit: measured and predicted over the first 10 s of its rows."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    for name, (meas, pred, unit) in idf.figures.items():
        m, p = np.asarray(meas), np.asarray(pred)
        n = min(len(m), int(10.0 / dt))
        fig, ax = plt.subplots(figsize=(8, 3))
        x = np.arange(n) * dt
        ax.plot(x, m[:n], lw=0.8, label="measured")
        ax.plot(x, p[:n], lw=0.8, ls="--", label="predicted")
        ax.set_xlabel("s (flying samples, concatenated)")
        ax.set_ylabel(str(unit))
        ax.set_title(f"identify: {name}")
        ax.legend(loc="upper right")
        fig.tight_layout()
        path = out / f"fit_{name}.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        paths.append(path)
    return paths


def markdown(log: Path, idf: Identified, values: dict[str, Value], sources: dict[str, str],
             segment: str, conditions_how: str) -> str:
    lines = [f"# Identification of {log.name}", "", f"Flying runs used: {segment}.",
             "Signals: " + "; ".join(f"{k}: {v}" for k, v in sources.items()) + ".", "",
             "| quantity | estimate ± standard error | what | from |", "|---|---|---|---|"]
    for name, unit, what in ROWS:
        e = idf.estimates.get(name)
        if e is not None:
            flag = "" if e.identified or name == "delay" else \
                " (not identified: SE over 25 % or r^2 under 0.25)"
            lines.append(f"| {name} | {e.text(unit)}{flag} | {what} | {e.source} |")
    if idf.missing:
        lines += ["", "Not identified (the vehicle file keeps the base file's value):", ""]
        lines += [f"- {k}: {why}" for k, why in idf.missing.items()]
    lines += ["", "## vehicle.yaml", "", "| key | value | from |", "|---|---|---|"]
    lines += [f"| {k} | {_fmt(v.value)} | {v.comment} |" for k, v in values.items()]
    lines += ["", f"conditions.yaml: {conditions_how}.", ""]
    return "\n".join(lines)
