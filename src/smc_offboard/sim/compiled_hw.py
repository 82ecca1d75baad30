"""The closed loop of :func:`smc_offboard.sim.loop.simulate` compiled by numba under the
conditions of ``params/conditions/`` (estimate noise, bias and lag; telemetry and setpoint links
with latency, jitter and loss; wind with Dryden gusts through rotor and airframe drag; centre of
gravity, motor lag and errors, mass and inertia mismatch, battery), for ``sosmc_hw``, the
paper's laws with differentiated or rebuilt Euler rates, and ``px4_cascade`` (the steps of
:mod:`.compiled_laws`).

As :mod:`.compiled`, nothing here restates an equation: numba compiles the functions the Python
loop calls (the laws' steps; the conditions'
:func:`~smc_offboard.conditions.estimate.estimate_of`,
:func:`~smc_offboard.conditions.delay.link_send`, ``link_best``, ``link_keep``,
:func:`~smc_offboard.conditions.wind.gust_step`, :func:`~smc_offboard.conditions.world.world_terms`;
the plant, RK4 and actuators), and this loop orders them as ``_PythonLoop._control_offboard``
does for an offboard law: per plant step the truth (kept for the estimate's lag), on a control
step an estimate sent on the telemetry link, a control step on each sample that arrives and its
command sent on the setpoint link, the command that arrives applied through the actuator and the
world; and as ``_control_onboard`` for an onboard one: on a control step the reference sent on
the setpoint link, the law stepped on the estimate and the reference held, its command applied.
The trajectory and the disturbances are evaluated in the loop (:func:`~.trajectories.reference_at`,
:func:`~.disturbances.disturbance_at`, which the Python loop's closures call).

Random draws: each source's Generator is the Python loop's (seeded alike by
:class:`~smc_offboard.conditions.world.Realisation`); its draws are taken in Python before the
loop, by the same calls in blocks (``standard_normal(N)`` gives the numbers of N / 12 successive
``standard_normal(12)`` calls, ``random(N)`` those of N ``random()`` calls), and read in the order
the Python loop reads them; more are drawn than the flight may use (each stream is the run's
own). So the history is the Python loop's bit for bit (``tests/test_sim_compiled_hw.py``).

Not covered, the Python loop runs instead (:func:`covers`): an estimate replaying a recorded
flight (``estimate.replay``), and, found during the run, a gap of more than :data:`PERIODS`
control periods between two samples an offboard law takes (the constants of each gap are tabled
before the loop; :data:`NEEDS_PYTHON`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from typing import Any

from smc_offboard.conditions import Realisation
from smc_offboard.conditions.delay import (
    link_best,
    link_keep,
    link_send,
    periods_between,
)
from smc_offboard.conditions.estimate import (
    BiasState,
    estimate_of,
    lag_passed,
)
from smc_offboard.conditions.wind import gust_step, wind_of
from smc_offboard.conditions.world import world_terms
from smc_offboard.core.params import Scenario
from smc_offboard.core.types import Command, ControlStatus, Reference, VehicleState
from smc_offboard.model.actuators import (
    IdealActuator,
    MotorActuator,
    ideal_input,
    motor_input,
)
from smc_offboard.model.dynamics import PlantConstants, PlantInput, derivatives
from smc_offboard.model.integrator import rk4_step12
from smc_offboard.sim import compiled as base
from smc_offboard.sim.compiled_laws import Controller, law_step_at, loop_law
from smc_offboard.sim.compiled_setup import (
    EST,
    HAS_LAST,
    LAG,
    LAST_T,
    LOST,
    READY,
    SENT,
    SP,
    SP_LAST,
    SP_MSGS,
    TEL,
    TEL_LAST,
    TEL_MSGS,
    WIND,
    Arrays,
    Constants,
    Link,
    N,
    Setup,
    U,
    arrays,
    constants,
    initial,
    setup,
)
from smc_offboard.sim.disturbances import (
    DisturbanceConstants,
    disturbance_at,
)
from smc_offboard.sim.trajectories import (
    reference_at,
)

#: The control periods between two samples whose constants are tabled (a longer gap, a run of
#: lost messages: the Python loop flies it).
PERIODS = 64

#: The run needs the Python loop (a gap beyond :data:`PERIODS`).
NEEDS_PYTHON = 3

def _plant_rate_world(tt: float, xs: Sequence[float], u: PlantInput, c: PlantConstants,
                      dk: DisturbanceConstants, has_dist: bool, extra: Any,
                      has_extra: bool) -> tuple[float, ...]:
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


def _send(link: Link, arr: Any, sent: Any, slot: Any, u: Any, ireg: Any, b: int, t: float,
          m: int) -> None:
    """:meth:`DelayLine.send` of message ``m`` at t; ``b`` the link's registers."""
    ireg[b + SENT] += 1
    if link.instant:
        ireg[b + READY] = m
        return
    lost, arrival, i = link_send(t, link.latency, link.jitter, link.loss, u, ireg[b + U])
    ireg[b + U] = i
    if lost:
        ireg[b + LOST] += 1
        return
    j = ireg[b + N]
    arr[j], sent[j], slot[j] = arrival, t, m
    ireg[b + N] = j + 1


def _receive(link: Link, arr: Any, sent: Any, slot: Any, ireg: Any, freg: Any, b: int,
             fb: int, t: float) -> int:
    """:meth:`DelayLine.receive` at t: the message taken, or -1."""
    if link.instant:
        m = ireg[b + READY]
        ireg[b + READY] = -1
        return int(m)
    count = ireg[b + N]
    if count == 0:
        return -1
    best = link_best(arr, sent, count, freg[fb], t)
    m = -1
    if best >= 0:
        m = slot[best]
        freg[fb] = sent[best]
    ireg[b + N] = link_keep(arr, sent, slot, count, t)
    return int(m)


def _estimate(cfg: Setup, c: Constants, a: Arrays, k: int, t: float,
              bias: BiasState) -> tuple[VehicleState, BiasState]:
    """A control step's estimate of the lagged truth."""
    ireg, out = a.ireg, a.out
    j = k
    if cfg.lag != 0.0:
        j = ireg[LAG]
        while j < k and lag_passed(out[j + 1, 0], t, cfg.lag):
            j += 1
        ireg[LAG] = j
    s = _state_at(out[j])
    if cfg.noisy:
        est, bias, i = estimate_of(c.estimate, bias, s, t, a.normals, ireg[EST], c.no_replay,
                                   False)
        ireg[EST] = i
    else:
        est = VehicleState(t, s.pos_enu_m, s.vel_enu_m_s, s.euler_rad, s.rates_flu_rad_s,
                           s.euler_rates_rad_s)
    return est, bias


def _sample(cfg: Setup, c: Constants, a: Arrays, k: int, t: float,
            bias: BiasState) -> BiasState:
    """A control step's estimate of the lagged truth, sent on the telemetry link."""
    ireg = a.ireg
    est, bias = _estimate(cfg, c, a, k, t, bias)
    m = ireg[TEL_MSGS]
    ireg[TEL_MSGS] = m + 1
    row = a.tel_store[m]
    row[0] = est.t_s
    for i in range(3):
        row[1 + i] = est.pos_enu_m[i]
        row[4 + i] = est.vel_enu_m_s[i]
        row[7 + i] = est.euler_rad[i]
        row[10 + i] = est.rates_flu_rad_s[i]
    _send(cfg.tel, a.tel_arr, a.tel_sent, a.tel_slot, a.tel_u, ireg, TEL, t, m)
    return bias


def _finite(cmd: Command) -> bool:
    tq = cmd.torque_flu_nm
    return (math.isfinite(cmd.thrust_n) and math.isfinite(tq[0]) and math.isfinite(tq[1])
            and math.isfinite(tq[2]))


def _control(cfg: Setup, law: Any, c: Constants, a: Arrays, t: float, hst: Any, cmd: Command,
             status: ControlStatus) -> tuple[int, Any, Command, ControlStatus]:
    """A control step on the sample the telemetry link delivers at t (if any), its command
    sent on the setpoint link; (DONE, BAD_COMMAND or NEEDS_PYTHON, the law's state, ...)."""
    ireg, freg = a.ireg, a.freg
    m = _receive(cfg.tel, a.tel_arr, a.tel_sent, a.tel_slot, ireg, freg, TEL, TEL_LAST, t)
    if m < 0:
        return base.DONE, hst, cmd, status
    r = a.tel_store[m]
    s = _state_at(r)
    steps = periods_between(ireg[HAS_LAST] != 0, freg[LAST_T], s.t_s, cfg.period)
    ireg[HAS_LAST] = 1
    freg[LAST_T] = s.t_s
    if steps > cfg.periods:
        return NEEDS_PYTHON, hst, cmd, status
    ref = reference_at(c.traj, s.t_s)  # the reference at the sample's time
    cmd, status, hst = law_step_at(law, hst, s, ref, steps, cfg.period)
    if not _finite(cmd):
        return base.BAD_COMMAND, hst, cmd, status
    tq = cmd.torque_flu_nm
    n = ireg[SP_MSGS]
    ireg[SP_MSGS] = n + 1
    row = a.sp_store[n]
    row[0], row[1], row[2], row[3] = cmd.thrust_n, tq[0], tq[1], tq[2]
    _send(cfg.sp, a.sp_arr, a.sp_sent, a.sp_slot, a.sp_u, ireg, SP, t, n)
    return base.DONE, hst, cmd, status


def _onboard(cfg: Setup, law: Any, c: Constants, a: Arrays, k: int, t: float,
             carry: Any) -> tuple[int, Any]:
    """An onboard law's control step (``_PythonLoop._control_onboard``): the reference at t
    sent on the setpoint link, the one it delivers held, the law stepped on the estimate."""
    x, hst, cmd, status, bias, act, held = carry
    ireg = a.ireg
    n = ireg[SP_MSGS]
    ireg[SP_MSGS] = n + 1
    ref, row = reference_at(c.traj, t), a.sp_store[n]
    for i in range(3):
        row[i], row[3 + i], row[6 + i] = ref.pos_enu_m[i], ref.vel_enu_m_s[i], ref.acc_enu_m_s2[i]
    row[9], row[10], row[11] = ref.yaw_rad, ref.yaw_rate_rad_s, ref.yaw_acc_rad_s2
    _send(cfg.sp, a.sp_arr, a.sp_sent, a.sp_slot, a.sp_u, ireg, SP, t, n)
    m = _receive(cfg.sp, a.sp_arr, a.sp_sent, a.sp_slot, ireg, a.freg, SP, SP_LAST, t)
    if m >= 0:
        r = a.sp_store[m]
        held = Reference((r[0], r[1], r[2]), (r[3], r[4], r[5]), (r[6], r[7], r[8]), r[9],
                         r[10], r[11])
    est, bias = _estimate(cfg, c, a, k, t, bias)
    cmd, status, hst = law_step_at(law, hst, est, held, 1, cfg.period)
    result = base.DONE if _finite(cmd) else base.BAD_COMMAND
    return result, (x, hst, cmd, status, bias, act, held)


def _actuate(cfg: Setup, c: Constants, a: Arrays, k: int, t: float, x: Any, carry: Any,
             cmd: Command, control_step: bool) -> Any:
    """The command the setpoint link delivers at t (an onboard law's own on a control step;
    else the one held) through the actuator and the world: the Python loop's ``_actuate``."""
    applied, ua, saturated, omega, gst = carry
    fresh = False
    if cfg.onboard:
        if control_step:
            applied, fresh = cmd, True
    else:
        m = _receive(cfg.sp, a.sp_arr, a.sp_sent, a.sp_slot, a.ireg, a.freg, SP, SP_LAST, t)
        if m >= 0:
            r = a.sp_store[m]
            applied, fresh = Command(r[0], (r[1], r[2], r[3])), True
    if fresh or k == 0 or not cfg.memoryless:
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
            i = a.ireg[WIND]
            gst, g = gust_step(c.gusts, gst, a.wind_n[i:i + 3])
            a.ireg[WIND] = i + 3
            wind = wind_of(cfg.mean, cfg.along, g)
        u, extra, has_extra = world_terms(c.world, t, x, ua, wind)
    return (applied, ua, saturated, omega, gst), u, extra, has_extra


def _rows(k0: int, k1: int, cfg: Setup, law: Any, c: Constants, a: Arrays, carry: Any) -> tuple[
        int, int, Any]:
    """Rows k0 .. k1 - 1 of the closed loop into ``a.out``; (outcome, row, carry)."""
    x_in, hst, cmd, status, bias, act, held = carry
    x = list(x_in)
    n, h = cfg.n, cfg.h
    for k in range(k0, k1):
        t = k * h
        row = a.out[k]
        base.record_truth(row, t, x)
        control_step = k % cfg.decimation == 0
        result = base.DONE
        if cfg.onboard:
            if control_step:
                result, (_, hst, cmd, status, bias, act, held) = _onboard(
                    cfg, law, c, a, k, t, (x, hst, cmd, status, bias, act, held))
        else:
            if control_step:
                bias = _sample(cfg, c, a, k, t, bias)
            result, hst, cmd, status = _control(cfg, law, c, a, t, hst, cmd, status)
        if result != base.DONE:
            return result, k, (x, hst, cmd, status, bias, act, held)
        act, u, extra, has_extra = _actuate(cfg, c, a, k, t, x, act, cmd, control_step)
        base.record_control(row, reference_at(c.traj, t), cmd, status, act[2], u)
        if k == n:
            return base.DONE, k + 1, (x, hst, cmd, status, bias, act, held)
        if cfg.world_active:
            x = rk4_step12(_plant_rate_world, t, x, h, u, c.consts, c.dist, cfg.has_dist,
                           extra, has_extra)
        else:
            x = rk4_step12(base.plant_rate, t, x, h, u, c.consts, c.dist, c.disturbed)
        for v in x:
            if not math.isfinite(v):
                return base.BAD_STATE, k + 1, (x, hst, cmd, status, bias, act, held)
    return base.DONE, k1, (x, hst, cmd, status, bias, act, held)


_rows._loop = True  # type: ignore[attr-defined]


@functools.cache
def _compiled() -> Callable[..., Any] | None:
    """The compiled chunk of rows (:func:`_rows`), or None without numba."""
    return base.jit_loop(_rows)


def covers(real: Realisation) -> bool:
    """The conditions this loop flies (all but an estimate replaying a recorded flight)."""
    return real.estimate.replay is None


def run_hw(x0: Sequence[float], n: int, h: float, decimation: int, sc: Scenario,
           disturbed: tuple[int, ...], consts: PlantConstants, ctrl: Controller,
           act: IdealActuator | MotorActuator, real: Realisation, hover: Command,
           euler_rates: str, progress: Callable[[float], None] | None = None) -> base.Outcome:
    """Rows 0 .. n of the closed loop of ``ctrl`` (fresh; :func:`covers` its flight) under
    ``real`` (as built for the flight; its links' counts are updated), as
    :func:`~smc_offboard.sim.loop.simulate` records them, the scenario's trajectory and
    disturbances evaluated in the loop; ``Outcome.result`` may be :data:`NEEDS_PYTHON`."""
    compiled = _compiled()
    if compiled is None:
        raise RuntimeError("the compiled loop needs numba (pip install -e '.[campaign]')")
    from numba.core.errors import NumbaError  # numba is there: _compiled() imported it

    onboard = bool(ctrl.onboard)
    cfg = setup(n, h, decimation, bool(disturbed), real, act, onboard, PERIODS)
    law = loop_law(ctrl, h * decimation, euler_rates, PERIODS)
    c = constants(consts, act, real, sc, disturbed)
    a = arrays(n, decimation, real, onboard)
    carry = initial(x0, ctrl, act, real, hover, sc)
    chunk = n + 1 if progress is None else max(1, (n + 1) // 50)
    k, result = 0, base.DONE
    while k <= n:
        try:
            result, k, carry = compiled(k, min(k + chunk, n + 1), cfg, law, c, a, carry)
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
        line.sent, line.lost = int(a.ireg[b + SENT]), int(a.ireg[b + LOST])
    return base.Outcome(a.out[:k], result)
