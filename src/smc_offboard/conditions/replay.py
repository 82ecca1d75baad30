"""A recorded estimate error, replayed (``estimate.replay``): the ``estimate - truth`` of one
real flight (``smc_offboard.logs.estimate_logs.replay_series``: ENU position less its frame
offset, velocity, roll / pitch / yaw, FLU body rates; a CSV on a uniform grid, time 0 at the
take-off) added to the truth of another flight instead of a random draw.

The series is aligned to the flight it is replayed into (:class:`ReplayClock`): its time 0 is
that flight's take-off (the true height first ``TAKEOFF_CLIMB_M`` above its first value, as
the series' own take-off is found in the log) or, with ``align: start``, its first state (a
flight spawned in the air). Before time 0 and after the series' end the error is held at its
first / last sample.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np

#: The true climb that marks a take-off (m): the series' own rule (``replay_series``).
TAKEOFF_CLIMB_M = 0.1
#: Columns: time, then 12 errors (position, velocity, attitude, body rates).
COLUMNS = 13


class ReplayError(ValueError):
    """The series file is unreadable or not a replay series (the message says why)."""


@dataclass(frozen=True)
class ReplaySeries:
    """The 12 errors at ``t = i dt``, i = 0..n-1 (linear between samples, held outside)."""

    dt_s: float
    rows: tuple[tuple[float, ...], ...]

    @property
    def duration_s(self) -> float:
        return (len(self.rows) - 1) * self.dt_s

    def at(self, t: float) -> tuple[float, ...]:
        """The errors ``t`` seconds after the series' time 0."""
        rows = self.rows
        x = t / self.dt_s
        if x <= 0.0:
            return rows[0]
        i = int(x)
        if i >= len(rows) - 1:
            return rows[-1]
        f = x - i
        a, b = rows[i], rows[i + 1]
        return tuple(u + f * (v - u) for u, v in zip(a, b, strict=True))


@cache
def load_series(path: str) -> ReplaySeries:
    """The series of a replay CSV (``.csv`` or ``.csv.gz``); :class:`ReplayError` if it is not
    one (unreadable, not 13 columns, fewer than 2 rows, times not uniform from 0)."""
    try:
        data = np.loadtxt(path, delimiter=",", comments="#", ndmin=2)
    except (OSError, ValueError) as exc:
        raise ReplayError(f"cannot read {path}: {exc}") from exc
    if data.shape[1] != COLUMNS or len(data) < 2:
        raise ReplayError(f"{path}: expected {COLUMNS} columns and 2 rows or more "
                          f"(estimate_logs.replay_series), got {data.shape}")
    t = data[:, 0]
    dt = float(t[1] - t[0])
    if not (t[0] == 0.0 and dt > 0.0 and np.allclose(np.diff(t), dt, rtol=1e-3, atol=1e-6)
            and np.isfinite(data).all()):
        raise ReplayError(f"{path}: times must be uniform from 0 and every value finite")
    return ReplaySeries(dt, tuple(tuple(float(v) for v in r) for r in data[:, 1:]))


class ReplayClock:
    """The replayed flight's time 0: its take-off (``align`` "takeoff") or its first state
    ("start"), from the true states seen (:meth:`since`)."""

    def __init__(self, align: str) -> None:
        self.align = align
        self.z0: float | None = None
        self.t0: float | None = None

    def since(self, t: float, z_true: float) -> float:
        """Seconds since time 0 at ``t`` (negative, i.e. held at the start, before it)."""
        if self.t0 is None:
            if self.z0 is None:
                self.z0 = z_true
                if self.align == "start":
                    self.t0 = t
            elif z_true > self.z0 + TAKEOFF_CLIMB_M:
                self.t0 = t
        return -1.0 if self.t0 is None else t - self.t0
