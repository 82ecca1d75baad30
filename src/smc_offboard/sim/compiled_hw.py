"""The closed loop of :func:`smc_offboard.sim.loop.simulate` for ``sosmc_hw``, compiled by numba,
under the conditions of ``params/conditions/`` (estimate noise, bias and lag; telemetry and
setpoint links with latency, jitter and loss; wind with Dryden gusts through rotor and airframe
drag; centre of gravity, motor lag and errors, mass and inertia mismatch, battery).

As :mod:`.compiled`, nothing here restates an equation: numba compiles the functions the Python
loop calls (:func:`~smc_offboard.control.sosmc_hw.hw_step`; the conditions'
:func:`~smc_offboard.conditions.estimate.estimate_of`,
:func:`~smc_offboard.conditions.delay.link_send`, ``link_best``, ``link_keep``,
:func:`~smc_offboard.conditions.wind.gust_step`, :func:`~smc_offboard.conditions.world.world_terms`;
the plant, RK4 and actuators), and this loop orders them as ``_PythonLoop._control_offboard``
does: per plant step the truth (kept for the estimate's lag), on a control step an estimate sent
on the telemetry link, a control step on each sample that arrives and its command sent on the
setpoint link, the command that arrives applied through the actuator and the world. The
trajectory and the disturbances are evaluated in the loop (:func:`~.trajectories.reference_at`,
:func:`~.disturbances.disturbance_at`, which the Python loop's closures call).

Random draws: each source's Generator is the Python loop's (seeded alike by
:class:`~smc_offboard.conditions.world.Realisation`); its draws are taken in Python before the
loop, by the same calls in blocks (``standard_normal(N)`` gives the numbers of N / 12 successive
``standard_normal(12)`` calls, ``random(N)`` those of N ``random()`` calls), and read in the order
the Python loop reads them; more are drawn than the flight may use (each stream is the run's
own). So the history is the Python loop's bit for bit (``tests/test_sim_compiled_hw.py``).

Not covered, the Python loop runs instead (:func:`covers`): an estimate replaying a recorded
flight (``estimate.replay``), and, found during the run, a gap of more than :data:`PERIODS`
control periods between two samples the law takes (the constants of each gap are tabled before
the loop; :data:`NEEDS_PYTHON`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import numpy as np

from smc_offboard.conditions import Realisation
from smc_offboard.conditions.delay import (
    DelayLine,
    link_best,
    link_keep,
    link_send,
    periods_between,
)
from smc_offboard.conditions.estimate import (
    BiasState,
    EstimateConstants,
    estimate_of,
    lag_passed,
)
from smc_offboard.conditions.wind import GustConstants, GustState, gust_step, wind_of
from smc_offboard.conditions.world import WorldConstants, world_terms
from smc_offboard.control.sosmc_hw import (
    HardwareSOSMC,
    HWLaw,
    HWPeriod,
    HWState,
    hw_step,
)
from smc_offboard.core.params import Scenario
from smc_offboard.core.types import Command, ControlStatus, VehicleState
from smc_offboard.model.actuators import (
    IdealActuator,
    MotorActuator,
    ideal_input,
    motor_input,
)
from smc_offboard.model.dynamics import PlantConstants, PlantInput, derivatives
from smc_offboard.model.integrator import rk4_step12
from smc_offboard.sim import compiled as base
from smc_offboard.sim.disturbances import (
    DisturbanceConstants,
    disturbance_at,
    disturbance_constants,
)
from smc_offboard.sim.trajectories import (
    TrajectoryConstants,
    reference_at,
    trajectory_constants,
)

#: The control periods between two samples whose constants are tabled (a longer gap, a run of
#: lost messages: the Python loop flies it).
PERIODS = 64

#: The run needs the Python loop (a gap beyond :data:`PERIODS`).
NEEDS_PYTHON = 3

# integer registers: the estimate's and the gusts' next normals, the oldest truth kept, whether
# a sample was taken, the messages stored on each link; then per link (TEL, SP) its next
# uniform, pending count, sent, lost and instant message
_EST, _WIND, _LAG, _HAS_LAST, _TEL_MSGS, _SP_MSGS = range(6)
TEL, SP = 6, 11
_U, _N, _SENT, _LOST, _READY = range(5)
# float registers: the last sample's time, each link's newest send time taken
_LAST_T, _TEL_LAST, _SP_LAST = range(3)


class _Link(NamedTuple):
    latency: float
    jitter: float
    loss: float
    instant: bool


class _Setup(NamedTuple):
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
    tel: _Link
    sp: _Link


class _Constants(NamedTuple):
    law: HWLaw
    table: tuple[HWPeriod, ...]  # the constants of 1 .. PERIODS control periods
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
    dist: DisturbanceConstants  # (arrays)


class _Arrays(NamedTuple):
    normals: np.ndarray  # the estimate's draws
    tel_u: np.ndarray  # the links' draws
    sp_u: np.ndarray
    wind_n: np.ndarray  # the gusts' draws
    out: np.ndarray  # (n + 1, ROW_WIDTH) the history
    tel_store: np.ndarray  # the estimates sent: t, pos, vel, euler, rates
    sp_store: np.ndarray  # the commands sent: thrust, torques
    tel_arr: np.ndarray  # pending on each link: arrival, send time, message
    tel_sent: np.ndarray
    tel_slot: np.ndarray
    sp_arr: np.ndarray
    sp_sent: np.ndarray
    sp_slot: np.ndarray
    ireg: np.ndarray
    freg: np.ndarray


def _plant_rate(tt: float, xs: Sequence[float], u: PlantInput, c: PlantConstants,
                dk: DisturbanceConstants, disturbed: Any) -> list[float]:
    """The Python loop's ``_rhs_plain``: x' of (14)-(25) with d(tt) added where it enters."""
    dx = derivatives(xs, u, c)
    if len(disturbed):
        d = disturbance_at(dk, tt)
        for i in disturbed:
            dx[i] = dx[i] + d[i]
    return dx


def _plant_rate_world(tt: float, xs: Sequence[float], u: PlantInput, c: PlantConstants,
                      dk: DisturbanceConstants, has_dist: bool, extra: Any,
                      has_extra: bool) -> list[float]:
    """The Python loop's ``_rhs``: x' of (14)-(25) plus the disturbance d(tt) and the world's
    extra terms (each None in the Python loop when absent)."""
    if has_dist:
        d = disturbance_at(dk, tt)
        if has_extra:
            return derivatives(xs, u, c, (
                d[0] + extra[0], d[1] + extra[1], d[2] + extra[2], d[3] + extra[3],
                d[4] + extra[4], d[5] + extra[5], d[6] + extra[6], d[7] + extra[7],
                d[8] + extra[8], d[9] + extra[9], d[10] + extra[10], d[11] + extra[11]))
        return derivatives(xs, u, c, d)
    if has_extra:
        return derivatives(xs, u, c, extra)
    return derivatives(xs, u, c)


def _state_at(r: Any) -> VehicleState:
    """A state stored as a row: t, pos, vel, euler, rates (no Euler rates: the law reads none)."""
    return VehicleState(r[0], (r[1], r[2], r[3]), (r[4], r[5], r[6]), (r[7], r[8], r[9]),
                        (r[10], r[11], r[12]), None)


def _send(link: _Link, arr: Any, sent: Any, slot: Any, u: Any, ireg: Any, b: int, t: float,
          m: int) -> None:
    """:meth:`DelayLine.send` of message ``m`` at t; ``b`` the link's registers."""
    ireg[b + _SENT] += 1
    if link.instant:
        ireg[b + _READY] = m
        return
    lost, arrival, i = link_send(t, link.latency, link.jitter, link.loss, u, ireg[b + _U])
    ireg[b + _U] = i
    if lost:
        ireg[b + _LOST] += 1
        return
    j = ireg[b + _N]
    arr[j], sent[j], slot[j] = arrival, t, m
    ireg[b + _N] = j + 1


def _receive(link: _Link, arr: Any, sent: Any, slot: Any, ireg: Any, freg: Any, b: int,
             fb: int, t: float) -> int:
    """:meth:`DelayLine.receive` at t: the message taken, or -1."""
    if link.instant:
        m = ireg[b + _READY]
        ireg[b + _READY] = -1
        return int(m)
    count = ireg[b + _N]
    if count == 0:
        return -1
    best = link_best(arr, sent, count, freg[fb], t)
    m = -1
    if best >= 0:
        m = slot[best]
        freg[fb] = sent[best]
    ireg[b + _N] = link_keep(arr, sent, slot, count, t)
    return int(m)


def _sample(cfg: _Setup, c: _Constants, a: _Arrays, k: int, t: float,
            bias: BiasState) -> BiasState:
    """A control step's estimate of the lagged truth, sent on the telemetry link."""
    ireg, out = a.ireg, a.out
    j = k
    if cfg.lag != 0.0:
        j = ireg[_LAG]
        while j < k and lag_passed(out[j + 1, 0], t, cfg.lag):
            j += 1
        ireg[_LAG] = j
    s = _state_at(out[j])
    if cfg.noisy:
        est, bias, i = estimate_of(c.estimate, bias, s, t, a.normals, ireg[_EST], c.no_replay,
                                   False)
        ireg[_EST] = i
    else:
        est = VehicleState(t, s.pos_enu_m, s.vel_enu_m_s, s.euler_rad, s.rates_flu_rad_s,
                           s.euler_rates_rad_s)
    m = ireg[_TEL_MSGS]
    ireg[_TEL_MSGS] = m + 1
    row = a.tel_store[m]
    row[0] = est.t_s
    for i in range(3):
        row[1 + i] = est.pos_enu_m[i]
        row[4 + i] = est.vel_enu_m_s[i]
        row[7 + i] = est.euler_rad[i]
        row[10 + i] = est.rates_flu_rad_s[i]
    _send(cfg.tel, a.tel_arr, a.tel_sent, a.tel_slot, a.tel_u, ireg, TEL, t, m)
    return bias


def _control(cfg: _Setup, c: _Constants, a: _Arrays, t: float, hst: HWState, cmd: Command,
             status: ControlStatus) -> tuple[int, HWState, Command, ControlStatus]:
    """A control step on the sample the telemetry link delivers at t (if any), its command
    sent on the setpoint link; (DONE, BAD_COMMAND or NEEDS_PYTHON, the law's state, ...)."""
    ireg, freg = a.ireg, a.freg
    m = _receive(cfg.tel, a.tel_arr, a.tel_sent, a.tel_slot, ireg, freg, TEL, _TEL_LAST, t)
    if m < 0:
        return base.DONE, hst, cmd, status
    r = a.tel_store[m]
    s = _state_at(r)
    steps = periods_between(ireg[_HAS_LAST] != 0, freg[_LAST_T], s.t_s, cfg.period)
    ireg[_HAS_LAST] = 1
    freg[_LAST_T] = s.t_s
    if steps > len(c.table):
        return NEEDS_PYTHON, hst, cmd, status
    ref = reference_at(c.traj, s.t_s)  # the reference at the sample's time
    cmd, status, hst = hw_step(c.law, c.table[steps - 1], hst, s, ref, cfg.period * steps)
    tq = cmd.torque_flu_nm
    if not (math.isfinite(cmd.thrust_n) and math.isfinite(tq[0]) and math.isfinite(tq[1])
            and math.isfinite(tq[2])):
        return base.BAD_COMMAND, hst, cmd, status
    n = ireg[_SP_MSGS]
    ireg[_SP_MSGS] = n + 1
    row = a.sp_store[n]
    row[0], row[1], row[2], row[3] = cmd.thrust_n, tq[0], tq[1], tq[2]
    _send(cfg.sp, a.sp_arr, a.sp_sent, a.sp_slot, a.sp_u, ireg, SP, t, n)
    return base.DONE, hst, cmd, status


def _actuate(cfg: _Setup, c: _Constants, a: _Arrays, k: int, t: float, x: Any,
             carry: Any) -> Any:
    """The command the setpoint link delivers at t (else the one held) through the actuator
    and the world: the Python loop's ``_actuate``."""
    applied, ua, saturated, omega, gst = carry
    m = _receive(cfg.sp, a.sp_arr, a.sp_sent, a.sp_slot, a.ireg, a.freg, SP, _SP_LAST, t)
    if m >= 0:
        r = a.sp_store[m]
        applied = Command(r[0], (r[1], r[2], r[3]))
    if m >= 0 or k == 0 or not cfg.memoryless:
        tq = applied.torque_flu_nm
        if cfg.motors:
            ua, saturated, omega, _ = motor_input(applied.thrust_n, tq[0], tq[1], tq[2],
                                                  c.model, c.real, omega, cfg.h)
        else:
            ua, saturated, _ = ideal_input(applied.thrust_n, tq[0], tq[1], tq[2], c.model,
                                           c.real, cfg.mismatch, cfg.top)
    u, extra, has_extra = ua, c.no_extra, False
    if cfg.world_active:
        wind = cfg.mean
        if cfg.windy and cfg.gusty:
            i = a.ireg[_WIND]
            gst, g = gust_step(c.gusts, gst, a.wind_n[i:i + 3])
            a.ireg[_WIND] = i + 3
            wind = wind_of(cfg.mean, cfg.along, g)
        u, extra, has_extra = world_terms(c.world, t, x, ua, wind)
    return (applied, ua, saturated, omega, gst), u, extra, has_extra


def _hw_rows(k0: int, k1: int, cfg: _Setup, c: _Constants, a: _Arrays, carry: Any) -> tuple[
        int, int, Any]:
    """Rows k0 .. k1 - 1 of the closed loop into ``a.out``; (outcome, row, carry)."""
    x_in, hst, cmd, status, bias, act = carry
    x = list(x_in)
    n, h = cfg.n, cfg.h
    for k in range(k0, k1):
        t = k * h
        row = a.out[k]
        base.record_truth(row, t, x)
        if k % cfg.decimation == 0:
            bias = _sample(cfg, c, a, k, t, bias)
        result, hst, cmd, status = _control(cfg, c, a, t, hst, cmd, status)
        if result != base.DONE:
            return result, k, (x, hst, cmd, status, bias, act)
        act, u, extra, has_extra = _actuate(cfg, c, a, k, t, x, act)
        base.record_control(row, reference_at(c.traj, t), cmd, status, act[2], u)
        if k == n:
            return base.DONE, k + 1, (x, hst, cmd, status, bias, act)
        if cfg.world_active:
            x = rk4_step12(_plant_rate_world, t, x, h, u, c.consts, c.dist, cfg.has_dist,
                           extra, has_extra)
        else:
            x = rk4_step12(_plant_rate, t, x, h, u, c.consts, c.dist, c.disturbed)
        for v in x:
            if not math.isfinite(v):
                return base.BAD_STATE, k + 1, (x, hst, cmd, status, bias, act)
    return base.DONE, k1, (x, hst, cmd, status, bias, act)


_hw_rows._loop = True  # type: ignore[attr-defined]


@functools.cache
def _compiled() -> Callable[..., Any] | None:
    """The compiled chunk of rows (:func:`_hw_rows`), or None without numba."""
    return base.jit_loop(_hw_rows)


def covers(real: Realisation) -> bool:
    """The conditions this loop flies (all but an estimate replaying a recorded flight)."""
    return real.estimate.replay is None


def _floats(v: Any) -> Any:
    """Every number of ``v`` (nested tuples) a float, bools kept: one numba type per field."""
    if isinstance(v, bool):
        return v
    if isinstance(v, tuple):
        return type(v)(*(_floats(e) for e in v)) if hasattr(v, "_fields") else tuple(
            _floats(e) for e in v)
    return float(v) if isinstance(v, int | float) else v


def _link(d: DelayLine) -> _Link:  # type: ignore[type-arg]
    return _Link(float(d.latency_s), float(d.jitter_s), float(d.loss), bool(d.instant))


def _setup(n: int, h: float, decimation: int, has_dist: bool, real: Realisation,
           act: IdealActuator | MotorActuator) -> _Setup:
    world, est = real.world, real.estimate
    wind = world.wind
    motors = isinstance(act, MotorActuator)
    return _Setup(n, h, decimation, h * decimation, has_dist, world.active, world.windy,
                  wind.gusts is not None, est.noisy, float(est.lag_s), motors,
                  not motors and act.real is not None,
                  act.top if isinstance(act, IdealActuator) else 0.0,
                  not motors or world.plant.motor_time_constant_s == 0.0,
                  _floats(wind.mean), _floats(wind._along), _link(real.telemetry),
                  _link(real.setpoints))


def _constants(ctrl: HardwareSOSMC, period: float, consts: PlantConstants,
               act: IdealActuator | MotorActuator, real: Realisation, sc: Scenario,
               disturbed: tuple[int, ...]) -> _Constants:
    vm = base._fields_of(base._Vehicle, act.vehicle)
    vr = vm if act.real is None else base._fields_of(base._Vehicle, act.real)
    law = _floats(ctrl.law._replace(vehicle=vm, loop=base._fields_of(base._Loop, ctrl.loop.p)))
    table = tuple(_floats(ctrl.period(period * s)) for s in range(1, PERIODS + 1))
    g = real.world.wind.gusts
    gusts = GustConstants(0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0) if g is None else _floats(
        g.constants)
    dk = disturbance_constants(sc.disturbances)
    def floats(v: Any) -> np.ndarray:
        return np.array(v, dtype=float)
    dist = DisturbanceConstants(np.array(dk.pulse, dtype=np.bool_), floats(dk.amplitude),
                                floats(dk.start), floats(dk.stop), floats(dk.omega),
                                floats(dk.phase), np.array(dk.pair_term, dtype=np.int64),
                                np.array(dk.pair_channel, dtype=np.int64))
    return _Constants(law, table, consts, vm, vr, _floats(real.world.constants), gusts,
                      real.estimate.constants, np.zeros(12), (0.0,) * 12,
                      np.array(disturbed, dtype=np.int64), trajectory_constants(sc.trajectory),
                      dist)


def _arrays(n: int, decimation: int, real: Realisation) -> _Arrays:
    """The tables, the draws (taken now from each source's Generator) and the buffers."""
    controls = n // decimation + 1
    est, tel, sp, gusts = real.estimate, real.telemetry, real.setpoints, real.world.wind.gusts
    normals = est.rng.standard_normal(24 * controls) if est.noisy else np.zeros(0)
    tel_u = tel.rng.random(2 * controls) if not tel.instant else np.zeros(0)
    sp_u = sp.rng.random(2 * controls) if not sp.instant else np.zeros(0)
    windy = real.world.active and real.world.windy and gusts is not None
    wind_n = gusts.rng.standard_normal(3 * (n + 1)) if windy and gusts else np.zeros(0)
    ireg = np.zeros(16, dtype=np.int64)
    ireg[TEL + _READY] = ireg[SP + _READY] = -1
    freg = np.array([0.0, -math.inf, -math.inf])
    return _Arrays(normals, tel_u, sp_u, wind_n, np.empty((n + 1, base.ROW_WIDTH)),
                   np.empty((controls, 13)), np.empty((controls, 4)), np.empty(controls),
                   np.empty(controls), np.empty(controls, dtype=np.int64), np.empty(controls),
                   np.empty(controls), np.empty(controls, dtype=np.int64), ireg, freg)


def _initial(x0: Sequence[float], ctrl: HardwareSOSMC, act: IdealActuator | MotorActuator,
             real: Realisation, hover: Command) -> Any:
    """The carry of the first row: plant, law, command and status, bias, actuator side."""
    z3, z4 = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0)
    est, g = real.estimate, real.world.wind.gusts
    b = est.bias
    bias = BiasState(np.array(b.walked, dtype=float), np.array(b.stage, dtype=float),
                     b.walked_once, float(b.t_bias))
    gst: GustState = (0.0, (0.0, 0.0), (0.0, 0.0)) if g is None else _floats(g.state)
    hover = Command(float(hover.thrust_n), _floats(hover.torque_flu_nm))
    omega = _floats(tuple(act.omega)) if isinstance(act, MotorActuator) else z4
    return ((*map(float, x0),), _floats(ctrl.state()), hover,
            ControlStatus(z4, z4, z4, z4, z4, z3, z3), bias,
            (hover, PlantInput(0.0, 0.0, 0.0, 0.0, 0.0), False, omega, gst))


def run_hw(x0: Sequence[float], n: int, h: float, decimation: int, sc: Scenario,
           disturbed: tuple[int, ...], consts: PlantConstants, ctrl: HardwareSOSMC,
           act: IdealActuator | MotorActuator, real: Realisation, hover: Command,
           progress: Callable[[float], None] | None = None) -> base.Outcome:
    """Rows 0 .. n of the closed loop of ``ctrl`` (fresh) under ``real`` (as built for the
    flight; its links' counts are updated), as :func:`~smc_offboard.sim.loop.simulate`
    records them, the scenario's trajectory and disturbances evaluated in the loop;
    ``Outcome.result`` may be :data:`NEEDS_PYTHON`."""
    compiled = _compiled()
    if compiled is None:
        raise RuntimeError("the compiled loop needs numba (pip install -e '.[campaign]')")
    from numba.core.errors import NumbaError  # numba is there: _compiled() imported it

    cfg = _setup(n, h, decimation, bool(disturbed), real, act)
    c = _constants(ctrl, h * decimation, consts, act, real, sc, disturbed)
    a = _arrays(n, decimation, real)
    carry = _initial(x0, ctrl, act, real, hover)
    chunk = n + 1 if progress is None else max(1, (n + 1) // 50)
    k, result = 0, base.DONE
    while k <= n:
        try:
            result, k, carry = compiled(k, min(k + chunk, n + 1), cfg, c, a, carry)
        except NumbaError as exc:
            why = base._reason(exc)
            base._broken.append(why)
            raise base.NotCompiled(f"numba could not compile the loop: {why}") from exc
        carry = ((*carry[0],), *carry[1:])
        if result != base.DONE:
            break
        if progress is not None:
            progress(min(k, n) / n if n else 1.0)
    for line, b in ((real.telemetry, TEL), (real.setpoints, SP)):
        line.sent, line.lost = int(a.ireg[b + _SENT]), int(a.ireg[b + _LOST])
    return base.Outcome(a.out[:k], result)
