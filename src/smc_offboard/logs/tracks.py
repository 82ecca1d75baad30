"""Time histories with the :data:`smc_offboard.core.history.COLUMNS` columns, rebuilt from a log.

* :func:`smc_history`: the scored phase straight from smc-offboard's SMC arrays (the
  controller's own samples), so that metrics from the log equal the live ones.
* :func:`telemetry_history`: the vehicle's telemetry on the time base of its most frequent
  state message (ATTITUDE, ATTITUDE_QUATERNION or LOCAL_POSITION_NED); the other state messages
  are interpolated linearly (not across gaps longer than :func:`max_gap`), setpoints held (zero
  order) from the last one received; what the log does not hold is NaN.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smc_offboard.analysis.metrics import wrap_pi
from smc_offboard.core.history import COLUMNS
from smc_offboard.logs.reader import RawLog, Series
from smc_offboard.logs.segments import Vehicle
from smc_offboard.wire.log_schema import PHASES

History = dict[str, np.ndarray]
ANGLES = frozenset({"phi", "theta", "psi", "psi_ref"})


def empty_history(n: int) -> History:
    return {c: np.full(n, np.nan) for c in COLUMNS}


def max_gap(t: np.ndarray) -> float:
    """Longest interval bridged by interpolation: 5 median sample intervals, at least 0.5 s."""
    return max(0.5, 5.0 * float(np.median(np.diff(t)))) if len(t) > 1 else 0.5


def interpolate(tb: np.ndarray, t: np.ndarray, y: np.ndarray, angle: bool = False) -> np.ndarray:
    """``y(t)`` at ``tb``; NaN outside ``t``'s span and inside gaps longer than max_gap."""
    ok = np.isfinite(y)
    t, y = t[ok], y[ok]
    if len(t) < 2:
        return np.full(len(tb), np.nan)
    out = np.interp(tb, t, np.unwrap(y) if angle else y)
    i = np.clip(np.searchsorted(t, tb), 1, len(t) - 1)
    bad = (tb < t[0]) | (tb > t[-1]) | (t[i] - t[i - 1] > max_gap(t))
    out[bad] = np.nan
    return wrap_pi(out) if angle else out


def max_age(t: np.ndarray) -> float:
    """How long a setpoint is held: 5 median intervals of its stream, at least 1 s (a
    ULog topic stops when its controller stops: its last value is not a setpoint any more)."""
    return max(1.0, 5.0 * float(np.median(np.diff(t)))) if len(t) > 1 else 1.0


def hold(tb: np.ndarray, t: np.ndarray, y: np.ndarray,
         age_s: float | None = None) -> np.ndarray:
    """Zero-order hold of ``y(t)`` at ``tb``; NaN before the first sample and, with ``age_s``,
    where the last sample is older than that."""
    if not len(t):
        return np.full(len(tb), np.nan)
    i = np.searchsorted(t, tb, side="right") - 1
    k = np.clip(i, 0, None)
    ok = i >= 0
    if age_s is not None:
        ok &= tb - t[k] <= age_s
    return np.where(ok, y[k], np.nan)


@dataclass(frozen=True)
class Telemetry:
    history: History
    base: str  # the message kind giving the time base
    setpoints: str | None  # the message giving x_ref..psi_ref, None if none


def _times(s: Series, clock_offset_s: float | None) -> np.ndarray:
    return s.t if clock_offset_s is None else s.boot_s - clock_offset_s


def setpoint_series(raw: RawLog, v: Vehicle) -> tuple[str, Series] | None:
    """The vehicle's POSITION_TARGET_LOCAL_NED, else the SET_POSITION_TARGET_LOCAL_NED sent to
    it (from the source sending most), else None."""
    own = raw.series["position_target"].from_source(v.sysid, v.compid)
    if len(own):
        return raw.names.get("position_target", "POSITION_TARGET_LOCAL_NED"), own
    sent = raw.series["set_position_target"]
    sent = sent.select((sent.cols["target"] // 256) == v.sysid)
    if not len(sent):
        return None
    srcs, n = np.unique(sent.src, return_counts=True)
    src = int(srcs[np.argmax(n)])
    return f"SET_POSITION_TARGET_LOCAL_NED from {src // 256}/{src % 256}", sent.select(
        sent.src == src)


def telemetry_history(raw: RawLog, v: Vehicle,
                      clock_offset_s: float | None = None) -> Telemetry | None:
    """The vehicle's telemetry; ``t_s`` is log time, or the vehicle's boot time minus
    ``clock_offset_s`` when given (to line up with the SMC arrays)."""
    state = {k: raw.series[k].from_source(v.sysid, v.compid)
             for k in ("attitude", "local_position")}
    if not len(state["attitude"]):
        state["attitude"] = raw.series["attitude_quaternion"].from_source(v.sysid, v.compid)
    base = max(state, key=lambda k: len(state[k]))
    if len(state[base]) < 2:
        return None
    tb = _times(state[base], clock_offset_s)
    h = empty_history(len(tb))
    h["t_s"] = tb
    for s in state.values():
        t = _times(s, clock_offset_s)
        for c, y in s.cols.items():
            h[c] = y.copy() if s is state[base] else interpolate(tb, t, y, c in ANGLES)
    sp = setpoint_series(raw, v)
    if sp is not None:
        t = _times(sp[1], clock_offset_s)
        for c in ("x_ref", "y_ref", "z_ref", "psi_ref"):
            h[c] = hold(tb, t, sp[1].cols[c], max_age(t))
    att_sp = raw.series["attitude_target"].from_source(v.sysid, v.compid)
    if len(att_sp):
        t = _times(att_sp, clock_offset_s)
        for c in ("phi", "theta"):
            h[f"{c}_ref"] = hold(tb, t, att_sp.cols[c], max_age(t))
    return Telemetry(h, base, None if sp is None else sp[0])


@dataclass(frozen=True)
class SmcRun:
    history: History
    clock_offset_s: float  # the autopilot's boot time (s) at t_s = 0
    t0_s: float  # log time of the first sample
    runs: int  # scored phases found (only the first is returned)


def smc_history(raw: RawLog) -> SmcRun | None:
    """The first scored phase (``phase == scenario``) of the SMC arrays, None if there is none."""
    s = raw.series["smc"]
    s = s.select(s.cols["phase"] == PHASES["scenario"])
    if len(s) < 2:
        return None
    starts = np.flatnonzero(np.diff(s.cols["t_s"]) < 0) + 1  # t_s restarts: another run
    end = int(starts[0]) if len(starts) else len(s)
    first = s.select(np.arange(len(s)) < end)
    h = {c: first.cols[c].astype(float) for c in COLUMNS}
    offset = float(np.median(first.boot_s - first.cols["t_s"]))
    return SmcRun(h, offset, float(first.t[0]), len(starts) + 1)


def select(h: History, mask: np.ndarray) -> History:
    return {c: v[mask] for c, v in h.items()}


def in_spans(t: np.ndarray, spans: list[tuple[float, float]]) -> np.ndarray:
    m = np.zeros(len(t), dtype=bool)
    for t0, t1 in spans:
        m |= (t >= t0) & (t <= t1)
    return m
