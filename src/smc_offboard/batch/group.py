"""A group of the batch engine (:mod:`smc_offboard.batch.engine`): samples flown on one plant
state of shape (N,), one RK4 step for all, each control class on its index subset."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from smc_offboard.batch import arrays
from smc_offboard.batch.arrays import Arr
from smc_offboard.batch.arrays import col as _col
from smc_offboard.batch.cascade_class import CascadeClass
from smc_offboard.batch.control_class import ControlClass
from smc_offboard.batch.disturbance import DisturbanceArrays
from smc_offboard.batch.estimate import EstimateArrays
from smc_offboard.batch.hardware_class import HardwareClass
from smc_offboard.batch.offboard_link import OffboardLinks, reference_at
from smc_offboard.batch.seen import RowTruth, Seen
from smc_offboard.batch.setup import AXES, BOUND_M, Outcome, SimSetup, unbounded
from smc_offboard.batch.sliding_class import SlidingClass
from smc_offboard.batch.trig import Trig
from smc_offboard.batch.world import WorldArrays
from smc_offboard.conditions import real_vehicle
from smc_offboard.core.params import plant_params
from smc_offboard.model.dynamics import PlantConstants, PlantInput, derivatives
from smc_offboard.model.integrator import rk4_step
from smc_offboard.sim.loop import initial_state
from smc_offboard.sim.trajectories import make_trajectory

RowHook = Callable[[int, list[Arr]], None]
#: ``on_command(cmd, samples, k)``: a command (T, tau_x, tau_y, tau_z) the laws computed on
#: row k for the group's samples ``samples`` (their places in the setups given).
CommandHook = Callable[[tuple[Arr, Arr, Arr, Arr], Arr, int], None]

#: The control class of each controller that is not one of the paper's sliding laws.
_CLASSES: dict[str, type[ControlClass]] = {"px4_cascade": CascadeClass,
                                           "sosmc_hw": HardwareClass}

# The scalar code, called with arrays of shape (N,) (its hints say float).
_derivatives: Any = derivatives
_rk4_step: Any = rk4_step
_PlantConstants: Any = PlantConstants
_PlantInput: Any = PlantInput


def loop_key(s: SimSetup) -> tuple[Any, ...]:
    """The sliding laws' control classes hold every control rate (each sample at its own);
    ``px4_cascade``'s one rate each; ``sosmc_hw``'s every Euler-rate source (it reads none)."""
    dec = s.decimation if s.controller == "px4_cascade" else 0
    rates = "" if s.controller == "sosmc_hw" else s.euler_rates  # it makes its own
    return (s.controller, s.actuator, dec, rates)


class Group:
    """Samples that share a trajectory, a step, a duration and the structure of their
    disturbances (:func:`smc_offboard.batch.engine.group_key`): one plant state for all of
    them, stepped together, and one control class (:class:`SlidingClass`,
    :class:`CascadeClass`, :class:`HardwareClass`) per controller, actuator kind and Euler-rate
    source among them (:func:`loop_key`), each sample at its own rate."""

    def __init__(self, setups: Sequence[SimSetup]) -> None:
        s0 = setups[0]
        sc = s0.scenario
        self.n_samples = len(setups)
        self.h = sc.ts_s
        self.n = s0.steps
        self.traj = make_trajectory(sc.trajectory)
        models = [plant_params(s.vehicle, s.scenario) for s in setups]
        plants = [real_vehicle(m, s.conditions) for m, s in zip(models, setups, strict=True)]
        self.consts = _PlantConstants(*(_col(c) for c in zip(*(PlantConstants.of(p)
                                                               for p in plants), strict=True)))
        self.x0 = [_col(c) for c in zip(*(initial_state(s.scenario) for s in setups),
                                        strict=True)]
        self.world = WorldArrays.of(setups, plants, self.h)
        self.dist = [DisturbanceArrays(list(ds)) for ds in zip(
            *(s.scenario.disturbances for s in setups), strict=True)]
        classes: dict[tuple[Any, ...], list[int]] = {}
        for i, s in enumerate(setups):
            classes.setdefault(loop_key(s), []).append(i)
        self.loops: list[ControlClass] = []
        for idx in classes.values():
            kind = _CLASSES.get(setups[idx[0]].controller, SlidingClass)
            loop = kind([setups[i] for i in idx], None if len(classes) == 1 else np.array(idx),
                         [models[i] for i in idx], [plants[i] for i in idx])
            mine = [setups[i] for i in idx]
            loop.sensor = EstimateArrays.of(mine, self.h, self.n)
            if not isinstance(loop, CascadeClass):  # offboard: estimate and command over links
                v = loop.vehicle
                hover = np.array([v.mass_kg * v.gravity_m_s2, *np.zeros((3, len(idx)))])
                period = np.array([self.h * s.decimation for s in mine], dtype=float)
                loop.links = OffboardLinks.of(mine, self.h, 15 if loop.reads_euler_rates else 12,
                                              period, hover)
            self.loops.append(loop)

    def run(self, on_row: RowHook | None = None, on_command: CommandHook | None = None,
            bound_m: float = BOUND_M) -> list[Outcome]:
        """Fly every sample; ``on_row(k, x)`` sees the plant state of each row (tests),
        ``on_command`` every command the laws compute (:data:`CommandHook`); neither changes
        the flight. ``bound_m``: the position error that ends a sample (``math.inf``: only a
        non-finite state or command does, as in ``sim.simulate``; the outcome's RMSE and
        maxima then cover flights beyond :data:`BOUND_M`)."""
        with np.errstate(all="ignore"):
            return _Flight(self, on_row, on_command, bound_m).run()


class _Flight:
    """A group's samples in flight (:meth:`Group.run`): the plant state, the control classes
    (each sample at its rate), the plant input scattered from them, the tracking errors'
    integrals and maxima and each sample's end; ended samples are dropped from every array once
    they are an eighth of them (the cascade's law keeps its state elsewhere: its groups fly
    ended samples on instead, and so do those of offboard laws under links)."""

    def __init__(self, group: Group, on_row: RowHook | None,
                 on_command: CommandHook | None = None, bound_m: float = BOUND_M) -> None:
        N = group.n_samples
        self.bound2 = bound_m * bound_m
        self.n_samples, self.h, self.n, self.traj = N, group.h, group.n, group.traj
        self.on_row, self.on_command = on_row, on_command
        self.x0, self.loops = group.x0, group.loops
        self.x = [a.copy() for a in group.x0]
        for lp in self.loops:
            lp.reset()
        self.compact = on_row is None and not any(
            isinstance(lp, CascadeClass) or lp.links is not None for lp in self.loops)
        self.orig = np.arange(N)  # each array place's sample
        self.dead_all = np.full(N, -1)
        self.acc_all, self.peak_all = np.zeros((len(AXES), N)), np.zeros((len(AXES), N))
        self.single = len(self.loops) == 1
        self.inputs = [np.zeros(N) for _ in range(5)]  # T, tau, W_G of every sample (scattered)
        self.inputs_of: PlantInput | None = None  # u when it is made of ``inputs``
        self.phi_ref, self.theta_ref = np.zeros(N), np.zeros(N)
        self.dist, self.consts = group.dist, group.consts
        self.u: PlantInput | None = None
        self.world = group.world
        if self.world is not None:
            self.world.reset()
        self.u_world: Any = None  # the input the rotors give (World.begin_step)
        self.extra: list[Arr] | None = None
        self.memo: dict[float, dict[int, Arr]] = {}
        self.acc = np.zeros((len(AXES), N))  # integral of e^2 dt, per axis of AXES and sample
        self.peak = np.zeros((len(AXES), N))
        self.errs, self.sq = np.empty((len(AXES), N)), np.empty((len(AXES), N))
        self.dead = np.full(N, -1)
        self.trig: Trig | None = None
        self.row_truth = RowTruth()
        self.t_prev = self.dt_prev = 0.0

    def run(self) -> list[Outcome]:
        h, n = self.h, self.n
        for k in range(n + 1):
            t = k * h
            ref = self.traj(t)
            self.trig = Trig(self.x[9:12])
            for lp in self.loops:
                self._control(lp, k, t, ref)
            self._score(k, t, ref)
            if k == n or bool((self.dead >= 0).all()):
                break
            dead = self.dead
            if (dead_count := int(np.count_nonzero(dead >= 0))) and self.compact and (
                    8 * dead_count >= len(dead)):
                self._drop_ended()
            elif dead_count:
                self._restart_ended(dead_count)
            if self.world is not None:
                trig = self.trig  # the row's: the world rotates by the same sines
                self.u_world, self.extra = self.world.begin_step(t, self.x, self.u, trig.sin,
                                                                 trig.cos)
            self.x = _rk4_step(self._rhs, t, self.x, h)
        return self._outcomes()

    def disturbance(self, t: float) -> dict[int, Arr]:
        """The disturbed channels at t (the row and RK4 stage times repeat: memoised)."""
        memo = self.memo
        out = memo.get(t)
        if out is None:
            if len(memo) > 8:
                memo.clear()
            out = memo[t] = {}
            for ds in self.dist:
                val = ds.value(t)
                for i in ds.channels:
                    out[i] = out[i] + val if i in out else val
        return out

    def _rhs(self, t: float, xs: list[Arr]) -> list[Arr]:
        trig = self.trig
        assert trig is not None
        world = self.world
        dx = list(_derivatives(xs, self.u if world is None else self.u_world, self.consts,
                               None, trig.sin, trig.cos))
        dist = self.disturbance(t)
        extra = self.extra
        if world is None or (extra is None and not dist):
            for i, val in dist.items():
                dx[i] = dx[i] + val
            return dx
        every = bool(world.active.all())
        for i in range(12):  # a world's sample: + (d + extra) on every channel, as sim.loop
            d = dist.get(i, 0.0)
            full = dx[i] + (d if extra is None else d + extra[i])
            dx[i] = full if every else np.where(world.active, full,
                                                dx[i] + d if i in dist else dx[i])
        return dx

    def _control(self, lp: ControlClass, k: int, t: float, ref: Any) -> None:
        """Control class ``lp`` on row k: the samples due get a command; their plant input (the
        whole class's when its motors lag) goes into the group's."""
        if lp.sensor is not None and lp.sensor.lagged:  # EstimateModel.push
            lp.sensor.push(k, self.row_truth.stack(k, self.x, self.trig, self.disturbance(t),
                                                   lp.reads_euler_rates), lp.idx)
        if lp.links is not None:
            self._control_linked(lp, k, t)
            return
        due = lp.due(k)
        if due is not None:
            pos, ctl = due
            cmd, sel = self._command(lp, pos, ctl, k, t, ref)
            if lp.lagged:  # new targets for these samples, every rotor lags
                target = ctl.targets(cmd)
                if pos is None:
                    lp.rotor_target = target
                else:
                    for full, part in zip(lp.rotor_target, target, strict=True):
                        full[pos] = part
                ui, sel = lp.lag(), lp.idx
            else:
                ui = ctl.actuate(cmd)
        elif lp.lagged:
            ui, sel = lp.lag(), lp.idx
        else:
            return
        self._scatter(ui, sel)

    def _command(self, lp: ControlClass, pos: Arr | None, ctl: ControlClass, k: int, t: float,
                 ref: Any) -> tuple[tuple[Arr, Arr, Arr, Arr], Arr | None]:
        """The command of the samples at ``pos`` of ``lp`` (None: all) by ``ctl``, and their
        places in the group (None: all); a non-finite one ends its sample."""
        if pos is None:
            sel = lp.idx
        else:
            sel = pos if lp.idx is None else lp.idx[pos]
            ctl.load_state(lp, pos)
        ctl.ref = ref
        cmd = ctl.control(t, self._seen(lp, pos, sel, k, t))
        self._check(cmd, sel, k)
        if sel is None:  # copies: the filter's state must not be written
            np.copyto(self.phi_ref, ctl.phi_ref)
            np.copyto(self.theta_ref, ctl.theta_ref)
        else:
            self.phi_ref[sel], self.theta_ref[sel] = ctl.phi_ref, ctl.theta_ref
        if pos is not None:
            ctl.store_state(lp, pos)
        return cmd, sel

    def _seen(self, lp: ControlClass, pos: Arr | None, sel: Arr | None, k: int,
              t: float) -> Seen:
        """What the samples at ``pos`` of ``lp`` (None: all; ``sel`` in the group) see at row
        k: the truth, or its estimate."""
        sensor = lp.sensor
        if sensor is not None and sensor.lagged:
            return sensor.estimate(k, t, pos, None)
        seen = self._truth(lp, sel, t)
        return seen if sensor is None else sensor.estimate(k, t, pos, seen)

    def _check(self, cmd: tuple[Arr, Arr, Arr, Arr], sel: Arr | None, k: int) -> None:
        """A non-finite command of the samples at ``sel`` (None: all) ends them at row k; the
        command hook sees it."""
        if self.on_command is not None:
            self.on_command(cmd, self.orig if sel is None else self.orig[sel], k)
        bad_cmd = ~np.isfinite(cmd[0] + cmd[1] + cmd[2] + cmd[3])
        if bad_cmd.any():
            dead = self.dead
            where = np.flatnonzero(bad_cmd) if sel is None else sel[bad_cmd]
            dead[where[dead[where] < 0]] = k

    def _control_linked(self, lp: ControlClass, k: int, t: float) -> None:
        """``sim.loop``'s ``_control_offboard`` for ``lp``: the estimate sent on each sample's
        control step, the law stepped on the messages that arrive, its command sent and the
        one received held by the actuator."""
        links = lp.links
        assert links is not None
        pos = lp.due_positions(k)
        if pos is None or len(pos):
            sel = lp.idx if pos is None else pos if lp.idx is None else lp.idx[pos]
            links.telemetry.send(np.arange(lp.n_samples) if pos is None else pos, t,
                                 self._seen(lp, pos, sel, k, t).stack())
        recv, msg = links.telemetry.receive_picked(t)
        if len(recv):
            t_msg = links.telemetry.last_sent[recv]
            ctl = lp.receivers(recv, links.steps(recv, t_msg))
            ctl.ref = reference_at(self.traj, t_msg)
            cmd = ctl.control(t_msg, Seen.of_stack(msg))
            sel = recv if lp.idx is None else lp.idx[recv]
            self._check(cmd, sel, k)
            self.phi_ref[sel], self.theta_ref[sel] = ctl.phi_ref, ctl.theta_ref
            ctl.store_state(lp, recv)
            links.setpoints.send(recv, t, np.array(cmd))
        took, got = links.setpoints.receive_picked(t)
        changed = k == 0 or bool(len(took))
        if len(took):
            links.applied = links.applied.copy()  # its rows may be held by the plant input
            links.applied[:, took] = got
        applied = (links.applied[0], links.applied[1], links.applied[2], links.applied[3])
        if lp.lagged:
            if changed:
                lp.rotor_target = lp.targets(applied)
            self._scatter(lp.lag(), lp.idx)
        elif changed:
            self._scatter(lp.actuate(applied), lp.idx)

    def _truth(self, lp: ControlClass, sel: Arr | None, t: float) -> Seen:
        """The truth (``sim.loop``'s) of the samples at ``sel`` (None: all) for ``lp``."""
        x, trig = self.x, self.trig
        assert trig is not None
        d = self.disturbance(t)
        if sel is None:
            return Seen.of_truth(x, trig, d, lp.reads_euler_rates)
        xs = [a[sel] for a in x]
        return Seen.of_truth(xs, trig.subset(sel, xs[9:12]), {i: v[sel] for i, v in d.items()},
                             lp.reads_euler_rates)

    def _scatter(self, ui: PlantInput, sel: Arr | None) -> None:
        """The plant input ``ui`` of the samples at ``sel`` (None: all) into the group's."""
        if self.single and sel is None:
            self.u = ui
            return
        u, inputs = self.u, self.inputs
        if self.single and u is not None and u is not self.inputs_of:
            for dst, last in zip(inputs, u, strict=True):
                np.copyto(dst, last)  # the last full input, then this part
        for dst, new in zip(inputs, ui, strict=True):
            dst[slice(None) if sel is None else sel] = new
        self.u = self.inputs_of = _PlantInput(*inputs)

    def _score(self, k: int, t: float, ref: Any) -> None:
        """The row: bounds and the tracking errors of setup.axis_errors."""
        x, errs, sq, dead = self.x, self.errs, self.sq, self.dead
        ex, ey, ez = errs[0], errs[1], errs[2]
        for i in range(3):
            np.subtract(x[i], ref.pos_enu_m[i], out=errs[i])
        total = x[0] + x[1]
        for a in x[2:]:
            np.add(total, a, out=total)
        ok = (ex * ex + ey * ey + ez * ez <= self.bound2) & np.isfinite(total)
        if not ok.all():
            dead[(dead < 0) & ~ok] = k
        if self.on_row is not None:
            self.on_row(k, x)
        t_next = (k + 1) * self.h
        dt_next = t_next - t if k < self.n else 0.0
        w = 0.5 * (self.dt_prev + dt_next)
        dpsi = x[11] - ref.yaw_rad
        if not np.abs(dpsi).max() <= math.pi:
            dpsi = np.where(np.abs(dpsi) <= math.pi, dpsi, arrays.wrap_pi(dpsi))
        errs[5] = dpsi
        np.subtract(x[9], self.phi_ref, out=errs[3])
        np.subtract(x[10], self.theta_ref, out=errs[4])
        np.multiply(errs, errs, out=sq)
        np.multiply(w, sq, out=sq)
        self.acc += sq
        np.maximum(self.peak, np.abs(errs), out=self.peak)
        self.dt_prev, self.t_prev = dt_next, t

    def _drop_ended(self) -> None:
        """Every array without the ended samples (their outcome kept in ``dead_all``)."""
        dead = self.dead
        live, gone = np.flatnonzero(dead < 0), np.flatnonzero(dead >= 0)
        self.dead_all[self.orig[gone]] = dead[gone]
        self.orig, self.dead = self.orig[live], dead[live]
        self.x, self.x0 = [a[live] for a in self.x], [a[live] for a in self.x0]
        self.consts = _PlantConstants(*(c[live] for c in self.consts))
        self.dist = [ds.take(live) for ds in self.dist]
        if self.world is not None:
            self.world = self.world.take(live)
        self.memo.clear()
        self.phi_ref, self.theta_ref = self.phi_ref[live], self.theta_ref[live]
        self.acc, self.peak = self.acc[:, live], self.peak[:, live]
        self.errs = np.empty((len(AXES), len(live)))
        self.sq = np.empty((len(AXES), len(live)))
        u = self.u
        assert u is not None
        made_of_inputs = u is self.inputs_of
        self.inputs = [a[live] for a in self.inputs]
        self.u = _PlantInput(*(a[live] if isinstance(a, np.ndarray) else a for a in u))
        if made_of_inputs:
            self.u = self.inputs_of = _PlantInput(*self.inputs)
        kept = []
        for lp in self.loops:
            if lp.idx is None:
                kept.append(lp.take(live))
            elif len(pos := np.flatnonzero(np.isin(lp.idx, live))):
                new_lp = lp.take(pos)
                new_lp.idx = np.searchsorted(live, lp.idx[pos])
                kept.append(new_lp)
        self.loops = kept
        self.trig = Trig(self.x[9:12])

    def _restart_ended(self, dead_count: int) -> None:
        """A finished sample flies on from its start, so that its numbers stay small (sin and
        cos of huge angles are slow); it is not read any more."""
        dead = self.dead
        ended = np.flatnonzero(dead >= 0) if dead_count < len(dead) else slice(None)
        for a, a0 in zip(self.x, self.x0, strict=True):
            a[ended] = a0[ended]
        self.trig = Trig(self.x[9:12])

    def _outcomes(self) -> list[Outcome]:
        duration, n = self.t_prev, self.n
        dead, acc, peak = self.dead_all, self.acc_all, self.peak_all
        dead[self.orig], acc[:, self.orig], peak[:, self.orig] = self.dead, self.acc, self.peak
        out = []
        for j in range(self.n_samples):
            if dead[j] >= 0:
                out.append(unbounded(int(dead[j])))
                continue
            out.append(Outcome({a: math.sqrt(float(acc[i, j]) / duration)
                                for i, a in enumerate(AXES)},
                               {a: float(peak[i, j]) for i, a in enumerate(AXES)}, True, n))
        return out
