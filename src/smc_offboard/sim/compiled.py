"""The closed loop of :func:`smc_offboard.sim.loop.simulate`, compiled by numba, where it can be.

The paper's laws: ``sosmc``, ``fosmc`` or ``sosmc_hga``, with either actuator (ideal, or the
mixer with motor lag), ``measured`` or ``rebuilt`` Euler rates, conditions that change only the
plant (no estimate error, instant links, no wind or other extra terms). Under every condition
but a replayed estimate, in :mod:`.compiled_hw` (which uses this module's helpers):
``sosmc_hw``, ``px4_cascade`` and the paper's laws with ``differentiated`` or ``rebuilt`` Euler
rates. Everything else (measured Euler rates beyond the plant's conditions, a replayed
estimate) runs in :func:`~smc_offboard.sim.loop.simulate`'s Python loop.

Nothing here restates an equation: numba compiles the very functions the Python loop calls
(the plant :func:`~smc_offboard.model.dynamics.derivatives`, the RK4 step, the control law
:func:`~smc_offboard.control.sliding.law_step` with its surfaces, filters, flat map, attitude
solve and allocation, the actuators' :func:`~smc_offboard.model.actuators.ideal_input` and
:func:`~smc_offboard.model.actuators.motor_input` with the mixer), registered with
``numba.extending.register_jitable``.
numba's ``math`` functions are libm's, as Python's are, and it does not reorder floating-point
operations, so the history is the Python loop's bit for bit (``tests/test_sim_compiled.py``);
where Python's own arithmetic is not libm's (``math.hypot``, ``x ** 2``) :mod:`.exact_math`
stands in. The trajectory and the disturbances are evaluated in the loop
(:func:`~.trajectories.reference_at`, :func:`~.disturbances.disturbance_at`, the functions
the Python loop's closures call) at the times the Python loop evaluates them.

numba comes with the ``campaign`` extra; without it :func:`available` is False. The compiled
code is cached on disk under a key of the sources it is compiled from, so an edit of any of
them compiles anew (``SMC_OFFBOARD_CACHE``, default ``~/.cache/smc-offboard``).
"""

from __future__ import annotations

import fcntl
import functools
import hashlib
import inspect
import math
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from smc_offboard.autopilots import px4_cascade as px4_loops
from smc_offboard.conditions import delay, estimate, wind, world
from smc_offboard.control import (
    attitude_solve,
    filters,
    flatmap,
    observers,
    px4_cascade,
    saturation,
    sliding,
    sosmc_hw,
    super_twisting,
    surfaces,
)
from smc_offboard.control.sliding import LawState, SlidingLaw, law_step
from smc_offboard.core import frames
from smc_offboard.core.params import Scenario
from smc_offboard.core.types import Command, ControlStatus, Reference, VehicleState
from smc_offboard.model import actuators, allocation, dynamics, integrator, mixer
from smc_offboard.model.actuators import (
    IdealActuator,
    MotorActuator,
    ideal_input,
    motor_input,
)
from smc_offboard.model.dynamics import (
    PlantConstants,
    PlantInput,
    derivatives,
    euler_rates,
)
from smc_offboard.model.integrator import rk4_step12
from smc_offboard.sim import disturbances, estimation, exact_math, trajectories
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

#: The modules the loop draws from: numba may compile every function in them (where the loop
#: calls it), and their sources key the cache.
MODULES = (allocation, frames, attitude_solve, filters, flatmap, sliding, surfaces, actuators,
           mixer, dynamics, integrator, saturation, super_twisting, observers, sosmc_hw, estimate,
           delay, wind, world, trajectories, disturbances, estimation, px4_loops, px4_cascade,
           exact_math)

#: The compiled loops beside this module's (:mod:`.compiled_hw`, the laws it flies in
#: :mod:`.compiled_laws`, their tables' :mod:`.flat_tuples`): compiled alike, in the key.
LOOP_MODULES = ("smc_offboard.sim.compiled_hw", "smc_offboard.sim.compiled_laws",
                "smc_offboard.sim.compiled_setup", "smc_offboard.sim.flat_tuples")

#: Columns of a row, after ``history.COLUMNS``: what the plant got as thrust.
ROW_WIDTH = 45

#: Outcomes of a chunk of rows.
DONE, BAD_COMMAND, BAD_STATE = 0, 1, 2


class _Vehicle(NamedTuple):
    """The fields of :class:`~smc_offboard.core.params.VehicleParams` that the loop reads."""

    mass_kg: float
    gravity_m_s2: float
    thrust_coeff_n_s2: float
    drag_coeff_nm_s2: float
    arm_length_m: float
    ixx_kg_m2: float
    iyy_kg_m2: float
    izz_kg_m2: float
    rotor_inertia_kg_m2: float
    omega_max_rad_s: float
    motor_time_constant_s: float


class _Loop(NamedTuple):
    """The fields of :class:`~smc_offboard.core.params.PositionLoopParams` that the loop reads."""

    kp_xy_1_s2: float
    kd_xy_1_s: float
    max_tilt_rad: float
    min_tilt_cos: float


def _fields_of(cls: Any, obj: object) -> Any:
    return cls(*(float(getattr(obj, f)) for f in cls._fields))


def _numba_law(law: SlidingLaw, vehicle: _Vehicle) -> Any:
    """``law`` as numba takes it: floats throughout, named tuples for its parameter objects."""
    def floats(t: Sequence[float]) -> Any:
        return tuple(float(v) for v in t)
    return law._replace(vehicle=vehicle, loop=_fields_of(_Loop, law.loop),  # type: ignore[arg-type]
                        c=floats(law.c), delta=floats(law.delta), neg_beta=floats(law.neg_beta),
                        hga_gain=floats(law.hga_gain), hga_pole=floats(law.hga_pole),
                        sigma_d=float(law.sigma_d),
                        filter_step=floats(law.filter_step))


def plant_rate(tt: float, xs: Sequence[float], u: PlantInput, c: PlantConstants,
               dk: DisturbanceConstants, disturbed: Any) -> tuple[float, ...]:
    """The Python loop's ``_rhs_plain``: x' of (14)-(25) with d(tt) added where it enters."""
    dx = derivatives(xs, u, c)
    if not len(disturbed):
        return dx
    d = disturbance_at(dk, tt)
    out = list(dx)
    for i in disturbed:
        out[i] = out[i] + d[i]
    return (out[0], out[1], out[2], out[3], out[4], out[5], out[6], out[7], out[8], out[9],
            out[10], out[11])


#: The disturbances and (disturbance, state) pairs the compiled loop's constants are padded
#: to: the shipped scenarios' (at most 1 and 5) share one numba type; more compile anew.
DISTURBANCE_TERMS, DISTURBANCE_PAIRS = 4, 16


def padded_disturbances(sc: Scenario) -> DisturbanceConstants:
    """The scenario's disturbance constants as numba takes them: tuples of fixed length
    (:data:`DISTURBANCE_TERMS`, :data:`DISTURBANCE_PAIRS`). Arrays would cost the loop a
    reference count at each of the four evaluations per plant step, about a third of it."""
    return disturbance_constants(sc.disturbances, DISTURBANCE_TERMS, DISTURBANCE_PAIRS)


def record_truth(row: Any, t: float, x: Sequence[float]) -> None:
    """The plant's state at t into a history row (``history.COLUMNS``)."""
    vel = dynamics.world_velocity(x)
    row[0] = t
    for i in range(3):
        row[1 + i] = x[i]
        row[4 + i] = vel[i]
        row[7 + i] = x[9 + i]
        row[10 + i] = x[6 + i]


def record_control(row: Any, ref: Reference, cmd: Command, status: ControlStatus,
                   saturated: bool, u: PlantInput) -> None:
    """The reference, the command, the law's status, the actuator's saturation and the thrust
    the plant got into a history row."""
    tq = cmd.torque_flu_nm
    for i in range(3):
        row[13 + i] = ref.pos_enu_m[i]
    row[16] = ref.yaw_rad
    row[17] = status.attitude_ref_rad[0]
    row[18] = status.attitude_ref_rad[1]
    row[19] = cmd.thrust_n
    row[20] = tq[0]
    row[21] = tq[1]
    row[22] = tq[2]
    row[23] = 1.0 if saturated else 0.0
    for i in range(4):
        row[24 + i] = status.sigma[i]
        row[28 + i] = status.error[i]
        row[32 + i] = status.error_rate[i]
        row[36 + i] = status.u_eq[i]
        row[40 + i] = status.u_sw[i]
    row[44] = u.thrust_n


def _rows(k0: int, k1: int, n: int, h: float, decimation: int, period: float,
          measured: bool, disturbed: Any, has_dist: bool, traj: TrajectoryConstants,
          dk: DisturbanceConstants, consts: PlantConstants, law: SlidingLaw, model: Any,
          real: Any, motors: bool,
          mismatch: bool, top: float, carry: Any, out: Any) -> tuple[int, int, Any]:
    """Rows k0 .. k1 - 1 of the closed loop into ``out``; (outcome, row, carry)."""
    x_in, st, cmd, status, u, saturated, omega = carry
    lagged = motors and real.motor_time_constant_s > 0.0  # the rotors move on every row
    tq = cmd.torque_flu_nm
    x = list(x_in)  # the plant state as the RK4 step gives it (a list)
    for k in range(k0, k1):
        t = k * h
        ref = reference_at(traj, t)
        pos, eul, rates = (x[0], x[1], x[2]), (x[9], x[10], x[11]), (x[6], x[7], x[8])
        if k % decimation == 0:
            # two calls: with and without measured Euler rates, the states are of two types
            if measured:
                tr = euler_rates(eul, rates)
                if has_dist:
                    d0 = disturbance_at(dk, t)
                    tr = (tr[0] + d0[9], tr[1] + d0[10], tr[2] + d0[11])
                cmd, status, st = law_step(law, st, VehicleState(
                    t, pos, dynamics.world_velocity(x), eul, rates, tr), ref)
            else:
                cmd, status, st = law_step(law, st, VehicleState(
                    t, pos, dynamics.world_velocity(x), eul, rates, None), ref)
            tq = cmd.torque_flu_nm
            if not (math.isfinite(cmd.thrust_n) and math.isfinite(tq[0])
                    and math.isfinite(tq[1]) and math.isfinite(tq[2])):
                return BAD_COMMAND, k, (x, st, cmd, status, u, saturated, omega)
            if not motors:
                u, saturated, _ = ideal_input(cmd.thrust_n, tq[0], tq[1], tq[2], model, real,
                                              mismatch, top)
        if motors and (lagged or k % decimation == 0):
            u, saturated, omega, _ = motor_input(cmd.thrust_n, tq[0], tq[1], tq[2], model, real,
                                                 omega, h)
        row = out[k]
        record_truth(row, t, x)
        record_control(row, ref, cmd, status, saturated, u)
        if k == n:
            return DONE, k + 1, (x, st, cmd, status, u, saturated, omega)
        x = rk4_step12(plant_rate, t, x, h, u, consts, dk, disturbed)
        for v in x:
            if not math.isfinite(v):
                return BAD_STATE, k + 1, (x, st, cmd, status, u, saturated, omega)
    return DONE, k1, (x, st, cmd, status, u, saturated, omega)


_rows._loop = True  # type: ignore[attr-defined]


def _loop_modules() -> tuple[Any, ...]:
    """This module and the other compiled loops' (imported here: they import this one)."""
    import importlib

    return (sys.modules[__name__], *(importlib.import_module(m) for m in LOOP_MODULES))


def _source_key() -> str:
    """A digest of what the compiled code is made of: its modules' sources and the versions."""
    import numba  # type: ignore[import-untyped,unused-ignore]

    h = hashlib.sha256(f"{numba.__version__} {sys.version}".encode())
    for m in (*MODULES, *_loop_modules()):
        h.update(inspect.getsource(m).encode())
    return h.hexdigest()[:16]


def _cache_dir() -> Path:
    root = os.environ.get("SMC_OFFBOARD_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "smc-offboard")
    return Path(root) / f"numba-{_source_key()}"


@functools.cache
def _registered() -> bool:
    """numba told of every function the loops may call (False: numba is not installed)."""
    try:
        from numba.extending import overload, register_jitable
    except ImportError:
        return False
    exact = (px4_loops.hypot, px4_loops.square)  # Python's arithmetic to the last bit
    loops = _loop_modules()
    for m in (*MODULES, *loops):
        for fn in vars(m).values():
            if (inspect.isfunction(fn) and fn.__module__ == m.__name__ and fn not in exact
                    and not getattr(fn, "_loop", False)):
                register_jitable(fn)  # the function itself, unchanged for Python callers
    overload(px4_loops.hypot)(lambda x, y: lambda x, y: exact_math.cpython_hypot(x, y))
    overload(px4_loops.square)(lambda x: lambda x: exact_math.libm_square(x))

    @overload(math.fmod)
    def _fmod(x: Any, y: Any, /) -> Any:  # not in numba's math; fmod is exact, as libm's
        def fmod(x: Any, y: Any, /) -> Any:
            return np.fmod(x, y)
        return fmod
    for m in loops:
        getattr(m, "register_overloads", lambda: None)()
    return True


def jit_loop(rows: Callable[..., Any]) -> Callable[..., Any] | None:
    """``rows`` (a loop's chunk of rows, marked ``_loop``) compiled, cached on disk where it
    can be; None without numba."""
    if not _registered():
        return None
    import numba
    from numba.core import config

    # the cache goes to a directory of its own, named by the sources' digest; where that
    # cannot be written, compile in memory (numba's other cache places know no digest)
    cache = _cache_dir()
    try:
        cache.mkdir(parents=True, exist_ok=True)
        writable = os.access(cache, os.W_OK)
    except OSError:
        writable = False
    if not writable:
        return numba.njit(rows)  # type: ignore[no-any-return]
    saved = config.CACHE_DIR  # type: ignore[attr-defined]
    try:
        config.CACHE_DIR = str(cache)  # type: ignore[attr-defined]
        jitted = numba.njit(rows, cache=True)
    finally:
        config.CACHE_DIR = saved  # type: ignore[attr-defined]
    _one_compile_at_a_time(jitted, rows, cache)
    return jitted  # type: ignore[no-any-return]


def _one_compile_at_a_time(jitted: Any, rows: Callable[..., Any], cache: Path) -> None:
    """Each specialisation of ``jitted`` compiled under an flock of its own beside the cache:
    two processes that need the same one at once (``smc-sim bench``'s or a campaign's workers,
    the test suite's) compile it once, the second waits and loads it from the cache; different
    specialisations still compile side by side. The compiled code is numba's, untouched."""
    compile_ = jitted.compile

    def compile(sig: Any) -> Any:
        name = hashlib.sha256(f"{rows.__module__}.{rows.__qualname__} {sig}".encode())
        with (cache / f"compile-{name.hexdigest()[:16]}.lock").open("a") as f:
            fcntl.flock(f, fcntl.LOCK_EX)
            try:
                return compile_(sig)
            finally:
                fcntl.flock(f, fcntl.LOCK_UN)

    jitted.compile = compile


@functools.cache
def _compiled() -> Callable[..., Any] | None:
    """The compiled chunk of rows (:func:`_rows`), or None without numba."""
    return jit_loop(_rows)


def _reason(exc: Exception) -> str:
    """The telling part of a numba error: the innermost failure (numba nests one per call it
    could not type) and where it is."""
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    inner = [i for i, ln in enumerate(lines) if "Failed in nopython mode pipeline" in ln]
    start = inner[-1] + 1 if inner and inner[-1] + 1 < len(lines) else 0
    what = lines[start] if lines else type(exc).__name__
    where = next((ln for ln in lines[start:] if ln.startswith("File ")), "")
    return f"{what} ({where.rstrip(':')})" if where else what


class NotCompiled(RuntimeError):
    """numba could not compile the loop (e.g. a law edited with what numba does not take)."""


_broken: list[str] = []  # why numba could not compile the loop, once it failed in this process


def available() -> bool:
    """numba is installed and has not failed to compile the loop in this process."""
    return not _broken and _compiled() is not None


class Outcome(NamedTuple):
    """What :func:`run` gives back: the rows done, and why it stopped."""

    rows: np.ndarray  # (rows done, ROW_WIDTH)
    result: int  # DONE, BAD_COMMAND (at row len(rows)) or BAD_STATE (after len(rows) rows)


def run(x0: Sequence[float], n: int, h: float, decimation: int, measured: bool, sc: Scenario,
        disturbed: tuple[int, ...], consts: PlantConstants, law: SlidingLaw,
        act: IdealActuator | MotorActuator,
        progress: Callable[[float], None] | None = None) -> Outcome:
    """Rows 0 .. n of the closed loop, as :func:`~smc_offboard.sim.loop.simulate` records them,
    the scenario's trajectory and disturbances evaluated in the loop.

    ``law`` is the controller's :class:`SlidingLaw` for the control period ``h * decimation``,
    ``act`` the actuator as reset for the flight (its vehicles, its rotors' state).
    """
    compiled = _compiled()
    if compiled is None:
        raise RuntimeError("the compiled loop needs numba (pip install -e '.[campaign]')")
    from numba.core.errors import NumbaError  # numba is there: _compiled() imported it

    traj, dk = trajectory_constants(sc.trajectory), padded_disturbances(sc)
    has_dist = bool(disturbed)
    motors = isinstance(act, MotorActuator)
    vm = _fields_of(_Vehicle, act.vehicle)
    real = act.real
    vr = vm if real is None else _fields_of(_Vehicle, real)
    top = act.top if isinstance(act, IdealActuator) else 0.0
    claw = _numba_law(law, vm)
    z3, z4 = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0)
    carry: Any = (
        [float(v) for v in x0], LawState.initial(),
        Command(vm.mass_kg * vm.gravity_m_s2, z3), ControlStatus(z4, z4, z4, z4, z4, z3, z3),
        PlantInput(0.0, 0.0, 0.0, 0.0, 0.0), False,
        tuple(map(float, act.omega)) if isinstance(act, MotorActuator) else z4)
    out = np.empty((n + 1, ROW_WIDTH))
    chunk = n + 1 if progress is None else max(1, (n + 1) // 50)
    k = 0
    result = DONE
    while k <= n:
        try:
            result, k, carry = compiled(
                k, min(k + chunk, n + 1), n, h, decimation, h * decimation, measured,
                np.array(disturbed, dtype=np.int64), has_dist, traj, dk, consts, claw, vm, vr,
                motors, not motors and real is not None, top, (tuple(carry[0]), *carry[1:]),
                out)
        except NumbaError as exc:
            why = _reason(exc)
            _broken.append(why)
            raise NotCompiled(f"numba could not compile the loop: {why}") from exc
        if result != DONE:
            break
        if progress is not None:
            progress(min(k, n) / n if n else 1.0)
    return Outcome(out[:k], result)
