"""The tables the compiled loop of :mod:`.compiled_hw` runs on: the flight's numbers and switches
(:class:`Setup`), the constants of the plant, actuator and conditions (:class:`Constants`; the
law's, :func:`~.compiled_laws.loop_law`, go apart, to the two functions that step it),
each random stream's draws, taken before the loop from the source's own Generator, with the
history and the links' buffers (:class:`Arrays`), and the first row's carry (:func:`initial`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from smc_offboard.conditions import Realisation
from smc_offboard.conditions.delay import DelayLine
from smc_offboard.conditions.estimate import BiasState, EstimateConstants
from smc_offboard.conditions.wind import GustConstants, GustState
from smc_offboard.conditions.world import WorldConstants
from smc_offboard.core.params import Scenario
from smc_offboard.core.types import Command, ControlStatus
from smc_offboard.model.actuators import IdealActuator, MotorActuator
from smc_offboard.model.dynamics import PlantConstants, PlantInput
from smc_offboard.sim import compiled as base
from smc_offboard.sim.compiled_laws import Controller, floats, initial_state
from smc_offboard.sim.disturbances import DisturbanceConstants
from smc_offboard.sim.trajectories import (
    TrajectoryConstants,
    reference_at,
    trajectory_constants,
)

# integer registers: the estimate's and the gusts' next normals, the oldest truth kept, whether
# a sample was taken, the messages stored on each link; then per link (TEL, SP) its next
# uniform, pending count, sent, lost and instant message
EST, WIND, LAG, HAS_LAST, TEL_MSGS, SP_MSGS = range(6)
TEL, SP = 6, 11
U, N, SENT, LOST, READY = range(5)
# float registers: the last sample's time, each link's newest send time taken
LAST_T, TEL_LAST, SP_LAST = range(3)


class Link(NamedTuple):
    latency: float
    jitter: float
    loss: float
    instant: bool


class Setup(NamedTuple):
    """The flight's numbers and switches."""

    n: int
    h: float
    decimation: int
    period: float
    has_dist: bool
    world_active: bool
    windy: bool
    gusty: bool
    noisy: bool
    lag: float
    motors: bool
    mismatch: bool
    top: float
    memoryless: bool
    mean: tuple[float, float, float]
    along: tuple[float, float]
    tel: Link
    sp: Link
    onboard: bool  # the law sees the estimate; the reference goes over the setpoint link
    periods: int  # the control periods between two samples an offboard law may take


class Constants(NamedTuple):
    consts: PlantConstants
    model: Any  # the actuator's vehicles (compiled._Vehicle)
    real: Any
    world: WorldConstants
    gusts: GustConstants
    estimate: EstimateConstants
    no_replay: np.ndarray
    no_extra: tuple[float, ...]  # the world's extra terms where there are none
    disturbed: np.ndarray
    traj: TrajectoryConstants
    dist: DisturbanceConstants  # (padded tuples)


class Arrays(NamedTuple):
    normals: np.ndarray  # the estimate's draws
    tel_u: np.ndarray  # the links' draws
    sp_u: np.ndarray
    wind_n: np.ndarray  # the gusts' draws
    out: np.ndarray  # (n + 1, ROW_WIDTH) the history
    tel_store: np.ndarray  # the estimates sent: t, pos, vel, euler, rates
    sp_store: np.ndarray  # sent: the commands (thrust, torques) or references (onboard)
    tel_arr: np.ndarray  # pending on each link: arrival, send time, message
    tel_sent: np.ndarray
    tel_slot: np.ndarray
    sp_arr: np.ndarray
    sp_sent: np.ndarray
    sp_slot: np.ndarray
    ireg: np.ndarray
    freg: np.ndarray


def link_of(d: DelayLine) -> Link:  # type: ignore[type-arg]
    return Link(float(d.latency_s), float(d.jitter_s), float(d.loss), bool(d.instant))


def setup(n: int, h: float, decimation: int, has_dist: bool, real: Realisation,
           act: IdealActuator | MotorActuator, onboard: bool, periods: int) -> Setup:
    world, est = real.world, real.estimate
    wind = world.wind
    motors = isinstance(act, MotorActuator)
    return Setup(n, h, decimation, h * decimation, has_dist, world.active, world.windy,
                  wind.gusts is not None, est.noisy, float(est.lag_s), motors,
                  not motors and act.real is not None,
                  act.top if isinstance(act, IdealActuator) else 0.0,
                  not motors or world.plant.motor_time_constant_s == 0.0,
                  floats(wind.mean), floats(wind._along), link_of(real.telemetry),
                  link_of(real.setpoints), onboard, periods)


def constants(consts: PlantConstants, act: IdealActuator | MotorActuator, real: Realisation,
              sc: Scenario, disturbed: tuple[int, ...]) -> Constants:
    vm = base._fields_of(base._Vehicle, act.vehicle)
    vr = vm if act.real is None else base._fields_of(base._Vehicle, act.real)
    g = real.world.wind.gusts
    gusts = GustConstants(0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0) if g is None else floats(
        g.constants)
    return Constants(consts, vm, vr, floats(real.world.constants), gusts,
                     real.estimate.constants, np.zeros(12), (0.0,) * 12,
                      np.array(disturbed, dtype=np.int64), trajectory_constants(sc.trajectory),
                      base.padded_disturbances(sc))


def arrays(n: int, decimation: int, real: Realisation, onboard: bool) -> Arrays:
    """The tables, the draws (taken now from each source's Generator) and the buffers."""
    controls = n // decimation + 1
    est, tel, sp, gusts = real.estimate, real.telemetry, real.setpoints, real.world.wind.gusts
    normals = est.rng.standard_normal(24 * controls) if est.noisy else np.zeros(0)
    tel_u = tel.rng.random(2 * controls) if not (tel.instant or onboard) else np.zeros(0)
    sp_u = sp.rng.random(2 * controls) if not sp.instant else np.zeros(0)
    windy = real.world.active and real.world.windy and gusts is not None
    wind_n = gusts.rng.standard_normal(3 * (n + 1)) if windy and gusts else np.zeros(0)
    ireg = np.zeros(16, dtype=np.int64)
    ireg[TEL + READY] = ireg[SP + READY] = -1
    freg = np.array([0.0, -math.inf, -math.inf])
    return Arrays(normals, tel_u, sp_u, wind_n, np.empty((n + 1, base.ROW_WIDTH)),
                   np.empty((controls, 13)), np.empty((controls, 12)), np.empty(controls),
                   np.empty(controls), np.empty(controls, dtype=np.int64), np.empty(controls),
                   np.empty(controls), np.empty(controls, dtype=np.int64), ireg, freg)


def initial(x0: Sequence[float], ctrl: Controller, act: IdealActuator | MotorActuator,
             real: Realisation, hover: Command, sc: Scenario) -> Any:
    """The carry of the first row: plant, law, command and status, bias, actuator side, the
    reference an onboard law holds."""
    z3, z4 = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0)
    est, g = real.estimate, real.world.wind.gusts
    b = est.bias
    bias = BiasState(np.array(b.walked, dtype=float), np.array(b.stage, dtype=float),
                     b.walked_once, float(b.t_bias))
    gst: GustState = (0.0, (0.0, 0.0), (0.0, 0.0)) if g is None else floats(g.state)
    hover = Command(float(hover.thrust_n), floats(hover.torque_flu_nm))
    omega = floats(tuple(act.omega)) if isinstance(act, MotorActuator) else z4
    return ((*map(float, x0),), initial_state(ctrl), hover,
            ControlStatus(z4, z4, z4, z4, z4, z3, z3), bias,
            (hover, PlantInput(0.0, 0.0, 0.0, 0.0, 0.0), False, omega, gst),
            floats(reference_at(trajectory_constants(sc.trajectory), 0.0)))
