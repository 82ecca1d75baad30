"""Each flight's history from the batch engine, opt-in (:func:`run_batch_histories`): the rows a
bench record needs (:func:`smc_offboard.sim.bench.record`), through the public hooks of
:meth:`smc_offboard.batch.group.Group.run` (``on_row``, ``on_command``); :func:`run_batch` and
its campaigns record nothing.

The columns (:data:`HISTORY_COLUMNS`) are ``sim.simulate``'s of the same name, row for row:
``t_s`` = k h; the plant's true ``x, y, z, psi``; the row's reference; the law's latest command
(the hover thrust before its first, as ``sim.loop``); ``saturated``: whether the mixer changes
the command the actuator holds (the law's own, or under links the one received: A^-1 u outside
[0, Omega_max^2], :func:`smc_offboard.model.actuators.ideal_input`). A flight ends, as in
``sim.simulate`` and unlike :func:`run_batch`'s 10 m bound, only at a non-finite command or
state, with :class:`~smc_offboard.sim.loop.SimulationDiverged`'s text (without the Python
exception the scalar loop appends when an RK4 stage raises).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from smc_offboard.batch.arrays import Arr, VehicleArrays, inverse
from smc_offboard.batch.cascade_class import CascadeClass
from smc_offboard.batch.engine import batch_groups
from smc_offboard.batch.group import Group
from smc_offboard.batch.setup import Outcome, SimSetup
from smc_offboard.core.history import COMMAND_COLUMNS
from smc_offboard.core.params import plant_params

#: The recorded columns (``sim.simulate``'s history has these among others).
HISTORY_COLUMNS = ("t_s", "x", "y", "z", "psi", "x_ref", "y_ref", "z_ref", "psi_ref",
                   *COMMAND_COLUMNS, "saturated")
_PER_SAMPLE = ("x", "y", "z", "psi", *COMMAND_COLUMNS, "saturated")
_STATE_OF = (0, 1, 2, 11)  # x, y, z, psi in the plant state


@dataclass(frozen=True)
class FlightHistory:
    """One flight: its rows (complete, or until it diverged), ``SimulationDiverged``'s text or
    None, ``SimResult``'s link counts and control rate, and its share of its group's wall
    time."""

    history: dict[str, np.ndarray]
    failed: str | None
    control_rate_hz: float
    wall_s: float
    link: dict[str, int] = field(default_factory=dict)


def _saturated(cmd: Arr, model: VehicleArrays) -> Arr:
    """1.0 where the command (4, N) leaves the rotors' range (the actuators' ``saturated``)."""
    sq = inverse((cmd[0], cmd[1], cmd[2], cmd[3]), model)
    lo = np.minimum(np.minimum(sq[0], sq[1]), np.minimum(sq[2], sq[3]))
    hi = np.maximum(np.maximum(sq[0], sq[1]), np.maximum(sq[2], sq[3]))
    return ((lo < 0.0) | (hi > model.top)).astype(float)


class HistoryRecorder:
    """The hooks (``on_command``, ``on_row``) that fill a group's rows: (columns, samples,
    rows) arrays, each sample's column contiguous."""

    def __init__(self, group: Group, setups: Sequence[SimSetup]) -> None:
        n, N = group.n, len(setups)
        self.group, self.setups = group, list(setups)
        self.data = np.empty((len(_PER_SAMPLE), N, n + 1))
        self.model = VehicleArrays([plant_params(s.vehicle, s.scenario) for s in setups])
        self.held = np.zeros((4, N))
        self.held[0] = [s.vehicle.mass_kg * s.vehicle.gravity_m_s2 for s in setups]
        self.sat = _saturated(self.held, self.model)
        self.bad_state = np.full(N, -1)
        self.bad_command = np.full(N, -1)
        self.linked = [lp for lp in group.loops if lp.links is not None]
        self.applied: list[Any] = [None] * len(self.linked)
        self.holds_own = np.ones(N, dtype=bool)  # the actuator holds the law's own command
        for lp in self.linked:
            self.holds_own[slice(None) if lp.idx is None else lp.idx] = False

    def on_command(self, cmd: tuple[Arr, Arr, Arr, Arr], where: Arr, k: int) -> None:
        c = np.array([np.broadcast_to(a, where.shape) for a in cmd])
        self.held[:, where] = c
        bad = ~np.isfinite(c.sum(axis=0))
        if bad.any():
            first = where[bad]
            first = first[self.bad_command[first] < 0]
            self.bad_command[first] = k
        own = self.holds_own[where]
        if own.any():
            self.sat[where[own]] = _saturated(c[:, own], self.model.subset(where[own]))

    def on_row(self, k: int, x: list[Arr]) -> None:
        for i, lp in enumerate(self.linked):  # the command received, when it changed
            links = lp.links
            assert links is not None
            if links.applied is not self.applied[i]:
                self.applied[i] = links.applied
                where = slice(None) if lp.idx is None else lp.idx
                self.sat[where] = _saturated(links.applied, lp.model)
        total = x[0] + x[1]
        for a in x[2:]:
            total = total + a
        bad = ~np.isfinite(total) & (self.bad_state < 0)
        if bad.any():
            self.bad_state[bad] = k
        d = self.data
        for c, i in enumerate(_STATE_OF):
            d[c, :, k] = x[i]
        d[4:8, :, k] = self.held
        d[8, :, k] = self.sat

    def flights(self, outcomes: Sequence[Outcome], wall_s: float) -> list[FlightHistory]:
        """Each sample's :class:`FlightHistory` from its outcome (``bound_m`` infinite: bounded
        means it stayed finite; ``steps`` its last row)."""
        g = self.group
        t = np.arange(g.n + 1) * g.h
        refs = [g.traj(v) for v in t.tolist()]
        common = {"t_s": t, "x_ref": np.array([r.pos_enu_m[0] for r in refs]),
                  "y_ref": np.array([r.pos_enu_m[1] for r in refs]),
                  "z_ref": np.array([r.pos_enu_m[2] for r in refs]),
                  "psi_ref": np.array([r.yaw_rad for r in refs])}
        links = self._link_counts()
        out = []
        for j, s in enumerate(self.setups):
            end, failed = outcomes[j].steps, None
            if outcomes[j].bounded:
                pass
            elif self.bad_command[j] == end and self.bad_state[j] != end:
                failed = f"{s.controller}: non-finite command at t = {end * g.h:.3f} s"
            else:  # the state of row ``end``, after the step from row end - 1
                failed = (f"{s.controller}: the plant state became non-finite at "
                          f"t = {(end - 1) * g.h:.3f} s")
            rows = end + 1 if failed is None else end
            h = {c: common[c][:rows] for c in ("t_s", "x_ref", "y_ref", "z_ref", "psi_ref")}
            h.update({c: self.data[i, j, :rows] for i, c in enumerate(_PER_SAMPLE)})
            out.append(FlightHistory({c: h[c] for c in HISTORY_COLUMNS}, failed,
                                     1.0 / (g.h * s.decimation), wall_s / len(self.setups),
                                     links[j]))
        return out

    def _link_counts(self) -> list[dict[str, int]]:
        """``SimResult.link`` of each sample: its links' counters, or with instant links one
        message per control step (an onboard law streams only setpoints)."""
        g = self.group
        out: list[dict[str, int]] = [{} for _ in self.setups]
        for lp in g.loops:
            places = range(lp.n_samples) if lp.idx is None else lp.idx.tolist()
            for pos, j in enumerate(places):
                controls = g.n // self.setups[j].decimation + 1
                if isinstance(lp, CascadeClass):
                    ref = lp.ref_link
                    sent = controls if ref is None else int(ref.sent[pos])
                    out[j] = {"telemetry_sent": 0, "telemetry_lost": 0, "setpoints_sent": sent,
                              "setpoints_lost": 0 if ref is None else int(ref.lost[pos])}
                elif lp.links is None:
                    out[j] = {"telemetry_sent": controls, "telemetry_lost": 0,
                              "setpoints_sent": controls, "setpoints_lost": 0}
                else:
                    tel, sp = lp.links.telemetry, lp.links.setpoints
                    out[j] = {"telemetry_sent": int(tel.sent[pos]),
                              "telemetry_lost": int(tel.lost[pos]),
                              "setpoints_sent": int(sp.sent[pos]),
                              "setpoints_lost": int(sp.lost[pos])}
        return out


def fly_group(setups: Sequence[SimSetup]) -> list[FlightHistory]:
    """One group's flights with their histories (every setup batchable and of one
    :func:`~smc_offboard.batch.engine.group_key`)."""
    started = time.perf_counter()
    group = Group(setups)
    rec = HistoryRecorder(group, setups)
    outcomes = group.run(on_row=rec.on_row, on_command=rec.on_command, bound_m=math.inf)
    return rec.flights(outcomes, time.perf_counter() - started)


def run_batch_histories(setups: Sequence[SimSetup]) -> list[FlightHistory]:
    """Every setup's :class:`FlightHistory`, in order, one group per
    :func:`~smc_offboard.batch.engine.group_key` (the whole group at once: its rows are held
    in memory, 9 x 8 bytes per sample and row). Every setup must be batchable (ValueError
    naming the first that is not)."""
    out: list[FlightHistory | None] = [None] * len(setups)
    for idx in batch_groups(setups):
        for i, f in zip(idx, fly_group([setups[i] for i in idx]), strict=True):
            out[i] = f
    return [f for f in out if f is not None]
