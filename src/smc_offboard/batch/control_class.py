"""A control class of a batch group: its samples' vehicles and actuators on arrays, the base
of the control laws' classes (:mod:`smc_offboard.batch.sliding_class`,
:mod:`smc_offboard.batch.cascade_class`)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from smc_offboard.batch import arrays
from smc_offboard.batch.arrays import Arr, VehicleArrays
from smc_offboard.batch.arrays import col as _col
from smc_offboard.batch.estimate import EstimateArrays
from smc_offboard.batch.offboard_link import OffboardLinks
from smc_offboard.batch.seen import Seen
from smc_offboard.batch.setup import SimSetup
from smc_offboard.core.params import VehicleParams
from smc_offboard.model.dynamics import PlantInput
from smc_offboard.sim.trajectories import make_trajectory

_PlantInput: Any = PlantInput  # built of arrays (its hints say float)


class ControlClass:
    """A control class of a group (:func:`smc_offboard.batch.group.loop_key`: controller,
    actuator kind, Euler-rate
    source; the cascade's control rate): its vehicles and actuators on arrays; subclasses add
    the control law (``control(t, seen)`` -> (T, tau_x, tau_y, tau_z) on what the controller
    sees at row time t (:class:`~smc_offboard.batch.seen.Seen`), with ``phi_ref``,
    ``theta_ref`` the attitude reference it generated).

    Each sample is controlled at its own rate: :meth:`due` gives, per row, the samples whose
    control step it is and the class of just those (:meth:`subset`, built once per pattern of
    rates), whose state is loaded from this one and stored back (:meth:`load_state`,
    :meth:`store_state`). The motors' lag runs on every sample every plant step (:meth:`lag`).
    """

    def __init__(self, setups: Sequence[SimSetup], idx: Arr | None,
                 models: Sequence[VehicleParams], plants: Sequence[VehicleParams]) -> None:
        s0 = setups[0]
        sc = s0.scenario
        self.idx = idx  # the samples' places in the group (None: all of them)
        self.sensor: EstimateArrays | None = None  # the estimate (set by the group)
        self.links: OffboardLinks | None = None  # an offboard law's links (set by the group)
        self.n_samples = len(setups)
        self.h = sc.ts_s
        self.setups, self.models, self.plants = list(setups), list(models), list(plants)
        self.decs = np.array([s.decimation for s in setups])
        self._rates = sorted(set(self.decs.tolist()))
        self._subsets: dict[tuple[int, ...], tuple[Arr, ControlClass]] = {}
        self._due_pos: dict[tuple[int, ...], Arr] = {}
        self.period = self.h * s0.decimation  # the cascade's (one rate per class)
        self.euler_rates = s0.euler_rates
        self.motors = s0.actuator == "motors"
        self.traj = make_trajectory(sc.trajectory)
        self.ref: Any = None  # the reference at the row (set by the group)
        self.vehicle = VehicleArrays([s.vehicle for s in setups])  # the controller's model
        self.model = VehicleArrays(models)  # the mixer's
        self.plant = VehicleArrays(plants)
        self.forward = np.array([m != p for m, p in zip(models, plants, strict=True)])
        taus = [p.motor_time_constant_s for p in plants]
        self.lagged = self.motors and any(t > 0.0 for t in taus)
        self.lag_a = _col([math.exp(-self.h / t) if t > 0.0 else 0.0 for t in taus])
        self.has_lag = np.array([t > 0.0 for t in taus])
        self.all_lag = bool(self.has_lag.all())
        self.hover_omega = _col([math.sqrt(max(m.hover_omega_sq, 0.0)) for m in models])
        self._omega: list[Any] = []
        self.rotor_target: list[Any] = []
        self.phi_ref: Any = 0.0
        self.theta_ref: Any = 0.0

    def reset(self) -> None:
        self._omega = [self.hover_omega.copy() for _ in range(4)]
        if self.sensor is not None:
            self.sensor.reset()
        if self.links is not None:
            self.links.reset()

    def _due_rates(self, k: int) -> tuple[int, ...]:
        """The control rates (plant steps per control step) whose step is row k."""
        return tuple(d for d in self._rates if k % d == 0)

    def due_positions(self, k: int) -> Arr | None:
        """The positions in the class of the samples whose control step is row k (None: all of
        them; empty: none)."""
        rates = self._due_rates(k)
        if len(rates) == len(self._rates):
            return None
        hit = self._due_pos.get(rates)
        if hit is None:
            hit = self._due_pos[rates] = np.flatnonzero(np.isin(self.decs, rates))
        return hit

    def due(self, k: int) -> tuple[Arr | None, ControlClass] | None:
        """(positions in the class, or None for all; the class that controls them) of the
        samples whose control step is row k, or None if there are none."""
        rates = self._due_rates(k)
        if not rates:
            return None
        pos = self.due_positions(k)
        if pos is None:
            return None, self
        hit = self._subsets.get(rates)
        if hit is None:
            hit = self._subsets[rates] = (pos, self.subset(pos))
        return hit

    def subset(self, pos: Arr) -> ControlClass:
        """The same class for the samples at ``pos`` (their state: :meth:`load_state`)."""
        return type(self)([self.setups[i] for i in pos], None, [self.models[i] for i in pos],
                          [self.plants[i] for i in pos])

    def take(self, pos: Arr) -> ControlClass:
        """This class for the samples at ``pos`` only, with their control and rotor state (the
        group drops the samples that have ended)."""
        out = self.subset(pos)
        out.load_state(self, pos)
        out._omega = [a[pos] for a in self._omega]
        out.sensor = None if self.sensor is None else self.sensor.take(pos)
        out.rotor_target = [a[pos] for a in self.rotor_target]
        return out

    def load_state(self, whole: ControlClass, pos: Arr) -> None:
        """Take the control state of the samples at ``pos`` from ``whole``."""

    def store_state(self, whole: ControlClass, pos: Arr) -> None:
        """Put the control state back into ``whole`` at ``pos``."""

    @property
    def reads_euler_rates(self) -> bool:
        """Whether the law reads the measured Euler rates (the truth's are computed for it)."""
        return False

    def control(self, t: Any, seen: Seen) -> tuple[Arr, Arr, Arr, Arr]:
        """The command on ``seen`` at t: the row's time, or (under links) each sample's
        message's (N,)."""
        raise NotImplementedError

    def receivers(self, pos: Arr, steps: Arr) -> ControlClass:
        """The class for the samples at ``pos`` with their control state, each at ``steps``
        control periods (an offboard law under links: :mod:`smc_offboard.batch.offboard_link`;
        put back with :meth:`store_state`)."""
        raise NotImplementedError

    # ---------------------------------------------------------------------------- actuators
    def actuate(self, cmd: tuple[Arr, Arr, Arr, Arr]) -> PlantInput:
        """IdealActuator / MotorActuator.apply (without lag: the rotors' targets)."""
        if not self.motors:
            omega_sq = arrays.inverse(cmd, self.model)
            wg = arrays.rotor_speed_sum(omega_sq)
            if self.forward.any():
                f = arrays.forward(omega_sq, self.plant)
                return _PlantInput(*(np.where(self.forward, a, b)
                                     for a, b in zip(f, cmd, strict=True)), wg)
            return _PlantInput(*cmd, wg)
        target = self.targets(cmd)
        if self.lagged:
            self.rotor_target = target
            return self.lag()
        return self._rotors(target)

    def targets(self, cmd: tuple[Arr, Arr, Arr, Arr]) -> list[Arr]:
        """The rotor speeds the mixer asks for (MotorActuator.apply before the lag)."""
        return [np.sqrt(s) for s in arrays.mix(*cmd, self.model)]

    def lag(self) -> PlantInput:
        if self.all_lag:
            self._omega = [t + (w - t) * self.lag_a
                           for w, t in zip(self._omega, self.rotor_target, strict=True)]
        else:
            self._omega = [np.where(self.has_lag, t + (w - t) * self.lag_a, t)
                           for w, t in zip(self._omega, self.rotor_target, strict=True)]
        return self._rotors(self._omega)

    def _rotors(self, w: list[Arr]) -> PlantInput:
        w1, w2, w3, w4 = w
        sq = (w1 * w1, w2 * w2, w3 * w3, w4 * w4)
        t, ax, ay, az = arrays.forward(sq, self.plant)
        return _PlantInput(t, ax, ay, az, -w1 + w2 - w3 + w4)
