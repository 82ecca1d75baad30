"""The batch engine: :func:`smc_offboard.sim.loop.simulate` for N samples at once, one numpy
operation per quantity for all of them (state arrays of shape (N,)).

Samples are grouped (:class:`Group`) by what their plant loop shares: trajectory, step,
duration and the kinds and channels of their disturbances; one plant state of shape (N,) per
group, one RK4 step for all. Inside a group, the samples that share a controller, an actuator
kind and an Euler-rate source form a control class (:class:`_Loop`; ``px4_cascade``'s also
share the control rate), which runs on its index subset of the state and scatters its plant
input back; each sample is controlled at its own rate (on a row, the class steps the samples
whose control step it is), so that mixed control rates share one plant step and one control
evaluation per row. Every number may
differ per sample: vehicle (mass, inertia, arm length, b, d, rotor inertia, motor lag,
Omega_max) of the controller's model, of the plant (scenario ``plant:`` overrides, condition
mismatch) and of the mixer, gains, position loop, initial state, disturbance amplitudes,
frequencies, phases and pulse times.

Each plant step is :func:`smc_offboard.model.integrator.rk4_step` over
:func:`smc_offboard.model.dynamics.derivatives` called with arrays; the controllers are the
paper's three (:class:`smc_offboard.control.sliding.SlidingModeController`) written with the
same operations in the same order (their attitude solve is
:mod:`smc_offboard.control.attitude_solve` itself). A sample's result is therefore the scalar
simulator's bit for bit (``tests/test_batch.py``); ``px4_cascade``
(:mod:`smc_offboard.batch.cascade`) to within rounding.

Batchable (:func:`batchable`): ``sosmc``, ``fosmc``, ``sosmc_hga``, ``px4_cascade``; actuator
``ideal`` or ``motors``; every Euler-rate source; conditions that only change the plant (mass,
inertia, thrust / drag coefficient errors, motor lag). Anything else (``sosmc_hw``, noise,
latency, loss, wind, centre of gravity, battery) runs through :func:`run_scalar`.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np

from smc_offboard.batch import arrays
from smc_offboard.batch.arrays import Arr, VehicleArrays
from smc_offboard.batch.arrays import col as _col
from smc_offboard.batch.cascade import Cascade
from smc_offboard.batch.setup import AXES, BOUND_M, Outcome, SimSetup, run_scalar, unbounded
from smc_offboard.conditions import Conditions, real_vehicle
from smc_offboard.conditions.schema import MotorConditions
from smc_offboard.control import attitude_solve
from smc_offboard.control.filters import CommandFilter, LowPass
from smc_offboard.control.sliding import PAPER_CONTROLLERS, make_sliding
from smc_offboard.control.surfaces import LinearSurface, SecondOrderSurface
from smc_offboard.core.params import (
    PulseDisturbance,
    PX4CascadeGains,
    SOSMCHGAGains,
    VehicleParams,
    plant_params,
)
from smc_offboard.model.dynamics import (
    FIRST_CHANNEL_EQ,
    PlantConstants,
    PlantInput,
    derivatives,
    euler_rates,
    rotation,
)
from smc_offboard.model.integrator import rk4_step
from smc_offboard.sim.loop import EULER_RATE_SOURCES, initial_state
from smc_offboard.sim.trajectories import make_trajectory

RowHook = Callable[[int, list[Arr]], None]
#: Samples stepped together at most: numpy's arrays stay in cache (fastest near 2-4 thousand).
CHUNK = 4096

# The scalar code, called with arrays of shape (N,) (its hints say float).
_derivatives: Any = derivatives
_rotation: Any = rotation
_euler_rates: Any = euler_rates
_rk4_step: Any = rk4_step
_body_acceleration: Any = attitude_solve.body_acceleration
_torques: Any = attitude_solve.torques
_PlantConstants: Any = PlantConstants
_PlantInput: Any = PlantInput


@functools.lru_cache(maxsize=256)
def _plant_only(c: Conditions) -> bool:
    """True when ``c`` changes nothing but the plant's parameters (no estimate, link, wind,
    centre of gravity or battery effects)."""
    rest = dataclasses.replace(c, name="", description="", seed=0, motors=MotorConditions(),
                               mismatch=dataclasses.replace(c.mismatch, mass_fraction=0.0,
                                                            inertia_fraction=(0.0, 0.0, 0.0)))
    return rest == Conditions("")


def batchable(setup: SimSetup) -> bool:
    """Whether :func:`run_batch` vectorises ``setup`` (else it runs :func:`run_scalar`)."""
    s = setup
    if not (s.controller in (*PAPER_CONTROLLERS, "px4_cascade")
            and s.actuator in ("ideal", "motors") and s.euler_rates in EULER_RATE_SOURCES
            and isinstance(s.decimation, int) and s.decimation >= 1
            and _plant_only(s.conditions)):
        return False
    if s.controller == "px4_cascade":
        return isinstance(s.gains, PX4CascadeGains)
    if s.controller == "sosmc_hga" and not isinstance(s.gains, SOSMCHGAGains):
        return False  # make_sliding builds plain SOSMC from such gains: rare, left to the scalar
    return _sliding_law(s) is not None


_LAWS: dict[tuple[str, Any], tuple[tuple[Any, ...], tuple[float, ...]] | None] = {}


def _sliding_law(s: SimSetup) -> tuple[tuple[Any, ...], tuple[float, ...]] | None:
    """(surfaces, beta) of ``s``'s controller (they depend on the name and the gains only), or
    None if the gains do not fit it; remembered per (name, gains)."""
    key = (s.controller, s.gains)
    try:
        return _LAWS[key]
    except KeyError:
        pass
    except TypeError:  # unhashable gains: not remembered
        key = None  # type: ignore[assignment]
    try:
        c = make_sliding(s.controller, s.gains, s.vehicle, s.position_loop)  # type: ignore[arg-type]
        law: tuple[tuple[Any, ...], tuple[float, ...]] | None = (c.surfaces, c.beta)
    except ValueError:
        law = None
    if key is not None:
        if len(_LAWS) > 256:
            _LAWS.clear()
        _LAWS[key] = law
    return law


@functools.lru_cache(maxsize=256)
def _filter_coefficients(omega: float, zeta: float, dt: float) -> tuple[Any, Any]:
    return CommandFilter(omega, zeta).coefficients(dt)


@functools.lru_cache(maxsize=1024)
def _pole(gain: float, time_constant_s: float, dt: float) -> tuple[float, float]:
    """(a, K (1 - a)) of LowPass(K, T) stepped over dt."""
    a = LowPass(gain, time_constant_s).pole(dt)
    return a, gain * (1.0 - a)


def _group_key(s: SimSetup) -> tuple[Any, ...]:
    sc = s.scenario
    return (sc.trajectory, sc.ts_s, sc.duration_s,
            tuple((type(d).__name__, d.channels) for d in sc.disturbances))


def _loop_key(s: SimSetup) -> tuple[Any, ...]:
    """The sliding laws' control classes hold every control rate (each sample at its own);
    ``px4_cascade``'s one rate each."""
    dec = s.decimation if s.controller == "px4_cascade" else 0
    return (s.controller, s.actuator, dec, s.euler_rates)


def run_batch(setups: Sequence[SimSetup], threads: int = 1) -> list[Outcome]:
    """The :class:`Outcome` of every setup, in order: batchable ones stepped together (group by
    group, see the module docstring, in chunks of at most :data:`CHUNK`), the others through
    :func:`run_scalar`. ``threads`` > 1 runs the chunks on that many threads (numpy releases
    the GIL inside its loops); the outcomes do not depend on it."""
    out: list[Outcome | None] = [None] * len(setups)
    groups: dict[tuple[Any, ...], list[int]] = {}
    for i, s in enumerate(setups):
        if batchable(s):
            groups.setdefault(_group_key(s), []).append(i)
        else:
            out[i] = run_scalar(s)
    chunks = []
    for idx in groups.values():
        size = min(CHUNK, -(-len(idx) // max(1, threads)))
        chunks += [idx[lo:lo + size] for lo in range(0, len(idx), size)]
    jobs = [Group([setups[i] for i in part]) for part in chunks]
    if threads > 1 and len(jobs) > 1:
        with ThreadPoolExecutor(threads) as pool:
            results = list(pool.map(Group.run, jobs))
    else:
        results = [g.run() for g in jobs]
    for part, res in zip(chunks, results, strict=True):
        for i, o in zip(part, res, strict=True):
            out[i] = o
    return [o for o in out if o is not None]


class _Disturbance:
    """One disturbance of the group's scenarios, its numbers per sample."""

    def __init__(self, ds: list[Any]) -> None:
        d0 = ds[0]
        self.pulse = isinstance(d0, PulseDisturbance)
        self.channels = [c - FIRST_CHANNEL_EQ for c in d0.channels]
        self.amplitude = _col([d.amplitude for d in ds])
        if self.pulse:
            self.start, self.stop = _col([d.start_s for d in ds]), _col([d.stop_s for d in ds])
        else:
            self.omega = _col([d.omega_rad_s for d in ds])
            self.phase = _col([d.phase_rad for d in ds])

    def take(self, pos: Arr) -> _Disturbance:
        """This disturbance for the samples at ``pos`` only."""
        out = copy.copy(self)
        for name in ("amplitude", "start", "stop", "omega", "phase"):
            if hasattr(self, name):
                setattr(out, name, getattr(self, name)[pos])
        return out

    def value(self, t: float) -> Arr:
        """:func:`smc_offboard.sim.disturbances.make_disturbance`'s value per sample."""
        if self.pulse:
            return np.where((self.start <= t) & (t < self.stop), self.amplitude, 0.0)
        return self.amplitude * np.sin(self.omega * t + self.phase)


class _Trig:
    """sin and cos of given arrays (the row's phi, theta, psi) computed once, handed to the
    scalar functions that take ``sin=`` and ``cos=``: the same array object gives the stored
    values (the row's state is read by the controllers and by RK4's first stage), any other
    array numpy's. A control class on an index subset gets the subset of the values."""

    def __init__(self, angles: Sequence[Arr], sins: list[Arr] | None = None,
                 coss: list[Arr] | None = None) -> None:
        self._a = tuple(angles)
        self._s = [np.sin(a) for a in angles] if sins is None else sins
        self._c = [np.cos(a) for a in angles] if coss is None else coss

    def sin(self, a: Arr) -> Arr:
        for b, v in zip(self._a, self._s):
            if a is b:
                return v
        return np.sin(a)

    def cos(self, a: Arr) -> Arr:
        for b, v in zip(self._a, self._c):
            if a is b:
                return v
        return np.cos(a)

    def subset(self, sel: Arr, angles: Sequence[Arr]) -> _Trig:
        """The values at ``sel`` for ``angles`` (this trig's angles at ``sel``)."""
        return _Trig(angles, [v[sel] for v in self._s], [v[sel] for v in self._c])


class _Actuated:
    """A control class of a group (:func:`_loop_key`: controller, actuator kind, Euler-rate
    source; the cascade's control rate): its vehicles and actuators on arrays; subclasses add
    the control law (``_control(t, x, trig, d)`` -> (T, tau_x, tau_y, tau_z) on the truth at
    row time t, with ``phi_ref``, ``theta_ref`` the attitude reference it generated).

    Each sample is controlled at its own rate: :meth:`due` gives, per row, the samples whose
    control step it is and the class of just those (:meth:`subset`, built once per pattern of
    rates), whose state is loaded from this one and stored back (:meth:`_load`, :meth:`_store`).
    The motors' lag runs on every sample every plant step (:meth:`_lag`)."""

    def __init__(self, setups: Sequence[SimSetup], idx: Arr | None,
                 models: Sequence[VehicleParams], plants: Sequence[VehicleParams]) -> None:
        s0 = setups[0]
        sc = s0.scenario
        self.idx = idx  # the samples' places in the group (None: all of them)
        self.n_samples = len(setups)
        self.h = sc.ts_s
        self.setups, self.models, self.plants = list(setups), list(models), list(plants)
        self.decs = np.array([s.decimation for s in setups])
        self._rates = sorted(set(self.decs.tolist()))
        self._subsets: dict[tuple[int, ...], tuple[Arr, _Actuated]] = {}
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
        self._target: list[Any] = []
        self.phi_ref: Any = 0.0
        self.theta_ref: Any = 0.0

    def reset(self) -> None:
        self._omega = [self.hover_omega.copy() for _ in range(4)]

    def due(self, k: int) -> tuple[Arr | None, _Actuated] | None:
        """(positions in the class, or None for all; the class that controls them) of the
        samples whose control step is row k, or None if there are none."""
        rates = tuple(d for d in self._rates if k % d == 0)
        if not rates:
            return None
        if len(rates) == len(self._rates):
            return None, self
        hit = self._subsets.get(rates)
        if hit is None:
            pos = np.flatnonzero(np.isin(self.decs, rates))
            hit = self._subsets[rates] = (pos, self.subset(pos))
        return hit

    def subset(self, pos: Arr) -> _Actuated:
        """The same class for the samples at ``pos`` (their state: :meth:`_load`)."""
        return type(self)([self.setups[i] for i in pos], None, [self.models[i] for i in pos],
                          [self.plants[i] for i in pos])

    def take(self, pos: Arr) -> _Actuated:
        """This class for the samples at ``pos`` only, with their control and rotor state (the
        group drops the samples that have ended)."""
        out = self.subset(pos)
        out._load(self, pos)
        out._omega = [a[pos] for a in self._omega]
        out._target = [a[pos] for a in self._target]
        return out

    def _load(self, whole: _Actuated, pos: Arr) -> None:
        """Take the control state of the samples at ``pos`` from ``whole``."""

    def _store(self, whole: _Actuated, pos: Arr) -> None:
        """Put the control state back into ``whole`` at ``pos``."""

    def _control(self, t: float, x: list[Arr], trig: _Trig, d: dict[int, Arr]) -> tuple[
            Arr, Arr, Arr, Arr]:
        raise NotImplementedError

    # ---------------------------------------------------------------------------- actuators
    def _actuate(self, cmd: tuple[Arr, Arr, Arr, Arr]) -> PlantInput:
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
            self._target = target
            return self._lag()
        return self._rotors(target)

    def targets(self, cmd: tuple[Arr, Arr, Arr, Arr]) -> list[Arr]:
        """The rotor speeds the mixer asks for (MotorActuator.apply before the lag)."""
        return [np.sqrt(s) for s in arrays.mix(*cmd, self.model)]

    def _lag(self) -> PlantInput:
        if self.all_lag:
            self._omega = [t + (w - t) * self.lag_a
                           for w, t in zip(self._omega, self._target, strict=True)]
        else:
            self._omega = [np.where(self.has_lag, t + (w - t) * self.lag_a, t)
                           for w, t in zip(self._omega, self._target, strict=True)]
        return self._rotors(self._omega)

    def _rotors(self, w: list[Arr]) -> PlantInput:
        w1, w2, w3, w4 = w
        sq = (w1 * w1, w2 * w2, w3 * w3, w4 * w4)
        t, ax, ay, az = arrays.forward(sq, self.plant)
        return _PlantInput(t, ax, ay, az, -w1 + w2 - w3 + w4)


class _Loop(_Actuated):
    """The paper's sliding-mode laws (:class:`~smc_offboard.control.sliding.
    SlidingModeController`) for a control class."""

    def __init__(self, setups: Sequence[SimSetup], idx: Arr | None,
                 models: Sequence[VehicleParams], plants: Sequence[VehicleParams]) -> None:
        super().__init__(setups, idx, models, plants)
        s0 = setups[0]
        # controller: surfaces for each sample's control period, reaching law, HGA, position
        # loop (the period h * decimation as sim.simulate computes it)
        periods = [self.h * s.decimation for s in setups]
        laws = [_sliding_law(s) for s in setups]
        surfs: list[list[Any]] = [[surf.for_period(dt) for surf in law[0]]
                                  for law, dt in zip(laws, periods, strict=True)
                                  if law is not None]
        self.second = isinstance(surfs[0][0], SecondOrderSurface)
        if self.second:
            # per channel (z, phi, theta, psi) x sample: the four channels in one operation
            self.c = np.array([[s[i].c for s in surfs] for i in range(4)], dtype=float)
            self.delta = np.array([[s[i].delta for s in surfs] for i in range(4)], dtype=float)
            self.d2 = self.delta * self.delta
        else:
            assert all(isinstance(s[0], LinearSurface) for s in surfs)
            self.lam = np.array([[s[i].lam for s in surfs] for i in range(4)], dtype=float)
        self.neg_beta = -np.array([[law[1][i] for law in laws if law is not None]
                                   for i in range(4)], dtype=float)
        self.hga = s0.controller == "sosmc_hga"
        if self.hga:
            hgas = [s.gains.hga for s in setups if isinstance(s.gains, SOSMCHGAGains)]
            self.sigma_d = _col([g.sigma_d for g in hgas])
            poles = [[_pole(k, tc, dt) for k, tc in zip(
                g.gain.as_tuple(), g.time_constant_s.as_tuple(), strict=True)]
                for g, dt in zip(hgas, periods, strict=True)]
            self.hga_a = np.array([[f[i][0] for f in poles] for i in range(4)], dtype=float)
            self.hga_ka = np.array([[f[i][1] for f in poles] for i in range(4)], dtype=float)
        loops = [s.position_loop for s in setups]
        self.kp = _col([p.kp_xy_1_s2 for p in loops])
        self.kd = _col([p.kd_xy_1_s for p in loops])
        self.max_tilt = _col([p.max_tilt_rad for p in loops])
        self.min_tilt_cos = _col([p.min_tilt_cos for p in loops])
        coeffs = [_filter_coefficients(p.filter_omega_rad_s, p.filter_zeta, dt)
                  for p, dt in zip(loops, periods, strict=True)]
        self.f_ad = [[_col([c[0][i][j] for c in coeffs]) for j in range(2)] for i in range(2)]
        self.f_bd = [_col([c[1][i] for c in coeffs]) for i in range(2)]
        self.f_w2 = _col([p.filter_omega_rad_s * p.filter_omega_rad_s for p in loops])
        self.f_2zw = _col([2.0 * p.filter_zeta * p.filter_omega_rad_s for p in loops])
        # the loop's state (set by run)
        self._fx: list[Any] = [None, None]
        self._fv: list[Any] = [None, None]
        self._hga_y: Any = None
        self._wg: Any = 0.0
        self._diff_t: Any = None  # the last control time per sample (differentiated)
        self._diff_e: tuple[Any, ...] = ()
        self.reset()

    def reset(self) -> None:
        super().reset()
        N = self.n_samples
        self._fx, self._fv = [None, None], [None, None]
        self._hga_y = np.zeros((4, N))
        self._wg = 0.0
        self._diff_t, self._diff_e = None, ()

    def _load(self, whole: _Actuated, pos: Arr) -> None:
        assert isinstance(whole, _Loop)  # every sample was controlled at row 0: arrays
        self._fx = [a[pos] for a in whole._fx]
        self._fv = [a[pos] for a in whole._fv]
        self._hga_y = whole._hga_y[:, pos]
        self._wg = whole._wg[pos]
        if whole._diff_t is not None:
            self._diff_t = whole._diff_t[pos]
            self._diff_e = tuple(a[pos] for a in whole._diff_e)

    def _store(self, whole: _Actuated, pos: Arr) -> None:
        assert isinstance(whole, _Loop)
        for mine, theirs in ((self._fx, whole._fx), (self._fv, whole._fv)):
            for a, b in zip(mine, theirs, strict=True):
                b[pos] = a
        whole._hga_y[:, pos] = self._hga_y
        whole._wg[pos] = self._wg
        if self._diff_t is not None:
            whole._diff_t[pos] = self._diff_t
            for a, b in zip(self._diff_e, whole._diff_e, strict=True):
                b[pos] = a

    # ------------------------------------------------------------------------------ control
    def _filters(self, u: tuple[Arr, Arr]) -> list[tuple[Arr, Arr, Arr]]:
        """Both command filters of the position loop (CommandFilter.update)."""
        out = []
        for i in range(2):
            if self._fx[i] is None:
                self._fx[i], self._fv[i] = u[i], np.zeros_like(u[i])
                out.append((u[i], np.zeros_like(u[i]), np.zeros_like(u[i])))
                continue
            (a00, a01), (a10, a11) = self.f_ad
            x, v = self._fx[i], self._fv[i]
            nx = a00 * x + a01 * v + self.f_bd[0] * u[i]
            nv = a10 * x + a11 * v + self.f_bd[1] * u[i]
            self._fx[i], self._fv[i] = nx, nv
            out.append((nx, nv, self.f_w2 * (u[i] - nx) - self.f_2zw * nv))
        return out

    def _control(self, t: float, x: list[Arr], trig: _Trig, d: dict[int, Arr]) -> tuple[
            Arr, Arr, Arr, Arr]:
        """SlidingModeController.update on the truth at row time t: (T, tau_x, tau_y, tau_z)."""
        v = self.vehicle
        r = self.ref if self.ref is not None else self.traj(t)
        phi, th, psi = x[9], x[10], x[11]
        P, Q, R = x[6], x[7], x[8]
        sin, cos = trig.sin, trig.cos
        rows = _rotation(phi, th, psi, sin, cos)
        vel = [a0 * x[3] + a1 * x[4] + a2 * x[5] for a0, a1, a2 in rows]
        rates: tuple[Arr, Arr, Arr] | None = None
        if self.euler_rates == "measured":
            er = _euler_rates((phi, th, psi), (P, Q, R), sin, cos)
            rates = tuple(er[i] + d[9 + i] if 9 + i in d else er[i]
                          for i in range(3))
        elif self.euler_rates == "differentiated":
            if self._diff_t is not None:  # each sample's control times increase
                dt = t - self._diff_t
                pe = self._diff_e
                rates = ((phi - pe[0]) / dt, (th - pe[1]) / dt, arrays.wrap_pi(psi - pe[2]) / dt)
            self._diff_t, self._diff_e = np.full(len(phi), t), (phi, th, psi)
        # position loop and flat mapping (control.flatmap)
        ax = r.acc_enu_m_s2[0] - self.kd * (vel[0] - r.vel_enu_m_s[0]) - self.kp * (
            x[0] - r.pos_enu_m[0])
        ay = r.acc_enu_m_s2[1] - self.kd * (vel[1] - r.vel_enu_m_s[1]) - self.kp * (
            x[1] - r.pos_enu_m[1])
        az_g = r.acc_enu_m_s2[2] + v.gravity_m_s2
        sp, cp = sin(psi), cos(psi)
        theta_c = arrays.atan2(ax * cp + ay * sp, az_g)
        phi_c = arrays.atan2((ax * sp - ay * cp) * np.cos(theta_c), az_g)
        lim = self.max_tilt
        phi_c = np.minimum(np.maximum(phi_c, -lim), lim)
        theta_c = np.minimum(np.maximum(theta_c, -lim), lim)
        (phr, phr_d, phr_dd), (thr, thr_d, thr_dd) = self._filters((phi_c, theta_c))
        self.phi_ref, self.theta_ref = phr, thr
        # sliding laws (control.sliding, control.surfaces)
        sf, cf = sin(phi), cos(phi)
        st, ct = sin(th), cos(th)
        qs_rc = Q * sf + R * cf
        if rates is None:
            rates = (P + qs_rc * (st / ct), Q * cf - R * sf, qs_rc / ct)
        phi_d, th_d, psi_d = rates
        E, ED = np.empty((4, len(phi))), np.empty((4, len(phi)))  # (channel, sample)
        sub = np.subtract
        sub(x[2], r.pos_enu_m[2], out=E[0])
        sub(phi, phr, out=E[1])
        sub(th, thr, out=E[2])
        E[3] = arrays.wrap_pi(psi - r.yaw_rad)
        sub(vel[2], r.vel_enu_m_s[2], out=ED[0])
        sub(phi_d, phr_d, out=ED[1])
        sub(th_d, thr_d, out=ED[2])
        sub(psi_d, r.yaw_rate_rad_s, out=ED[3])
        if self.second:  # SecondOrderSurface.evaluate
            c, d2 = self.c, self.d2
            rr = E * E + d2
            q = np.float_power(rr, -0.25)
            sg = ED + c * E * q
            ueq = -c * (0.5 * E * E + d2) * (q / rr) * ED
        else:  # LinearSurface.evaluate
            sg = ED + self.lam * E
            ueq = -self.lam * ED
        usw = self.neg_beta * np.sign(sg)
        if self.hga:  # LowPass.update on every step, used inside the band
            y = self.hga_a * self._hga_y + self.hga_ka * usw
            self._hga_y = y
            usw = np.where(np.abs(sg) <= self.sigma_d, y, usw)
        cc = np.maximum(cf * ct, self.min_tilt_cos)
        thrust = v.mass_kg * (v.gravity_m_s2 + r.acc_enu_m_s2[2] + ueq[0] + usw[0]) / cc
        acc = (phr_dd + ueq[1] + usw[1], thr_dd + ueq[2] + usw[2],
               r.yaw_acc_rad_s2 + ueq[3] + usw[3])
        _, omega_dot = _body_acceleration(
            (sf, cf, st, ct), (P, Q, R), (phi_d, th_d, psi_d), acc)
        tx, ty, tz = _torques(v, (P, Q, R), omega_dot,
                                            self._wg)
        self._wg = arrays.rotor_speed_sum(arrays.inverse(
            (thrust, tx, ty, tz), v))
        return thrust, tx, ty, tz


class _CascadeLoop(_Actuated):
    """``px4_cascade`` for a control class (:mod:`smc_offboard.batch.cascade`): onboard, on the
    truth at the control rate, the reference as received (instant)."""

    def __init__(self, setups: Sequence[SimSetup], idx: Arr | None,
                 models: Sequence[VehicleParams], plants: Sequence[VehicleParams]) -> None:
        super().__init__(setups, idx, models, plants)
        self.law = Cascade(setups, [s.vehicle for s in setups], self.period)

    def reset(self) -> None:
        super().reset()
        self.law.reset(self.n_samples)

    def _control(self, t: float, x: list[Arr], trig: _Trig, d: dict[int, Arr]) -> tuple[
            Arr, Arr, Arr, Arr]:
        r = self.ref if self.ref is not None else self.traj(t)
        rows = _rotation(x[9], x[10], x[11], trig.sin, trig.cos)
        vel = [a0 * x[3] + a1 * x[4] + a2 * x[5] for a0, a1, a2 in rows]
        cmd, self.phi_ref, self.theta_ref = self.law.update(x, vel, r, self.period)
        return cmd


class Group:
    """Samples that share a trajectory, a step, a duration and the structure of their
    disturbances (:func:`_group_key`): one plant state for all of them, stepped together, and
    one control class (:class:`_Loop`, :class:`_CascadeLoop`) per controller, actuator kind
    and Euler-rate source among them (and control rate for the cascade), each sample at its
    own rate."""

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
        self.dist = [_Disturbance(list(ds)) for ds in zip(*(s.scenario.disturbances
                                                             for s in setups), strict=True)]
        classes: dict[tuple[Any, ...], list[int]] = {}
        for i, s in enumerate(setups):
            classes.setdefault(_loop_key(s), []).append(i)
        self.loops: list[_Actuated] = []
        for idx in classes.values():
            kind = _CascadeLoop if setups[idx[0]].controller == "px4_cascade" else _Loop
            self.loops.append(kind([setups[i] for i in idx],
                                   None if len(classes) == 1 else np.array(idx),
                                   [models[i] for i in idx], [plants[i] for i in idx]))

    def run(self, on_row: RowHook | None = None) -> list[Outcome]:
        """Fly every sample; ``on_row(k, x)`` sees the plant state of each row (tests)."""
        with np.errstate(all="ignore"):
            return self._run(on_row)

    def _run(self, on_row: RowHook | None) -> list[Outcome]:
        N, h, n = self.n_samples, self.h, self.n
        x0, loops = self.x0, self.loops
        x = [a.copy() for a in x0]
        for lp in loops:
            lp.reset()
        # ended samples are dropped from every array once they are an eighth of them (the
        # cascade's law keeps its state elsewhere: its groups fly ended samples on instead)
        compact = on_row is None and all(isinstance(lp, _Loop) for lp in loops)
        orig = np.arange(N)  # each array place's sample
        dead_all = np.full(N, -1)
        acc_all, peak_all = np.zeros((len(AXES), N)), np.zeros((len(AXES), N))
        single = len(self.loops) == 1
        inputs = [np.zeros(N) for _ in range(5)]  # T, tau, W_G of every sample (scattered)
        inputs_of: PlantInput | None = None  # u when it is made of ``inputs``
        phi_ref, theta_ref = np.zeros(N), np.zeros(N)
        dist = self.dist
        consts = self.consts
        u: PlantInput | None = None

        memo: dict[float, dict[int, Arr]] = {}

        def disturbance(t: float) -> dict[int, Arr]:
            """The disturbed channels at t (the row and RK4 stage times repeat: memoised)."""
            out = memo.get(t)
            if out is None:
                if len(memo) > 8:
                    memo.clear()
                out = memo[t] = {}
                for ds in dist:
                    val = ds.value(t)
                    for i in ds.channels:
                        out[i] = out[i] + val if i in out else val
            return out

        def f(t: float, xs: list[Arr]) -> list[Arr]:
            dx = _derivatives(xs, u, consts, None, trig.sin, trig.cos)
            for i, val in disturbance(t).items():
                dx[i] = dx[i] + val
            return dx

        acc = np.zeros((len(AXES), N))  # integral of e^2 dt, per axis of AXES and sample
        peak = np.zeros((len(AXES), N))
        errs, sq = np.empty((len(AXES), N)), np.empty((len(AXES), N))
        dead = np.full(N, -1)
        bound2 = BOUND_M * BOUND_M
        t_prev = 0.0
        dt_prev = 0.0
        for k in range(n + 1):
            t = k * h
            ref = self.traj(t)
            trig = _Trig(x[9:12])
            for lp in loops:
                due = lp.due(k)
                if due is not None:
                    pos, ctl = due
                    if pos is None:
                        sel = lp.idx
                    else:
                        sel = pos if lp.idx is None else lp.idx[pos]
                        ctl._load(lp, pos)
                    ctl.ref = ref
                    xs = x if sel is None else [a[sel] for a in x]
                    d = disturbance(t)
                    cmd = ctl._control(t, xs, trig if sel is None else trig.subset(sel, xs[9:12]),
                                       d if sel is None else {i: v[sel] for i, v in d.items()})
                    bad_cmd = ~np.isfinite(cmd[0] + cmd[1] + cmd[2] + cmd[3])
                    if bad_cmd.any():
                        where = np.flatnonzero(bad_cmd) if sel is None else sel[bad_cmd]
                        dead[where[dead[where] < 0]] = k
                    if sel is None:  # copies: the filter's state must not be written
                        np.copyto(phi_ref, ctl.phi_ref)
                        np.copyto(theta_ref, ctl.theta_ref)
                    else:
                        phi_ref[sel], theta_ref[sel] = ctl.phi_ref, ctl.theta_ref
                    if pos is not None:
                        ctl._store(lp, pos)
                    if lp.lagged:  # new targets for these samples, every rotor lags
                        target = ctl.targets(cmd)
                        if pos is None:
                            lp._target = target
                        else:
                            for full, part in zip(lp._target, target, strict=True):
                                full[pos] = part
                        ui, sel = lp._lag(), lp.idx
                    else:
                        ui = ctl._actuate(cmd)
                elif lp.lagged:
                    ui, sel = lp._lag(), lp.idx
                else:
                    continue
                if single and sel is None:
                    u = ui
                else:
                    if single and u is not None and u is not inputs_of:
                        for dst, last in zip(inputs, u, strict=True):
                            np.copyto(dst, last)  # the last full input, then this part
                    for dst, new in zip(inputs, ui, strict=True):
                        dst[slice(None) if sel is None else sel] = new
                    u = inputs_of = _PlantInput(*inputs)
            # the row: bounds and the tracking errors of setup.axis_errors
            ex, ey, ez = errs[0], errs[1], errs[2]
            for i in range(3):
                np.subtract(x[i], ref.pos_enu_m[i], out=errs[i])
            total = x[0] + x[1]
            for a in x[2:]:
                np.add(total, a, out=total)
            ok = (ex * ex + ey * ey + ez * ez <= bound2) & np.isfinite(total)
            if not ok.all():
                dead[(dead < 0) & ~ok] = k
            if on_row is not None:
                on_row(k, x)
            t_next = (k + 1) * h
            dt_next = t_next - t if k < n else 0.0
            w = 0.5 * (dt_prev + dt_next)
            dpsi = x[11] - ref.yaw_rad
            if not np.abs(dpsi).max() <= math.pi:
                dpsi = np.where(np.abs(dpsi) <= math.pi, dpsi, arrays.wrap_pi(dpsi))
            errs[5] = dpsi
            np.subtract(x[9], phi_ref, out=errs[3])
            np.subtract(x[10], theta_ref, out=errs[4])
            np.multiply(errs, errs, out=sq)
            np.multiply(w, sq, out=sq)
            acc += sq
            np.maximum(peak, np.abs(errs), out=peak)
            dt_prev, t_prev = dt_next, t
            if k == n or bool((dead >= 0).all()):
                break
            if (dead_count := int(np.count_nonzero(dead >= 0))) and compact and (
                    8 * dead_count >= len(dead)):
                live, gone = np.flatnonzero(dead < 0), np.flatnonzero(dead >= 0)
                dead_all[orig[gone]] = dead[gone]
                orig, dead = orig[live], dead[live]
                x, x0 = [a[live] for a in x], [a[live] for a in x0]
                consts = _PlantConstants(*(c[live] for c in consts))
                dist = [ds.take(live) for ds in dist]
                memo.clear()
                phi_ref, theta_ref = phi_ref[live], theta_ref[live]
                acc, peak = acc[:, live], peak[:, live]
                errs, sq = np.empty((len(AXES), len(live))), np.empty((len(AXES), len(live)))
                assert u is not None
                made_of_inputs = u is inputs_of
                inputs = [a[live] for a in inputs]
                u = _PlantInput(*(a[live] if isinstance(a, np.ndarray) else a for a in u))
                if made_of_inputs:
                    u = inputs_of = _PlantInput(*inputs)
                kept = []
                for lp in loops:
                    if lp.idx is None:
                        kept.append(lp.take(live))
                    elif len(pos := np.flatnonzero(np.isin(lp.idx, live))):
                        new_lp = lp.take(pos)
                        new_lp.idx = np.searchsorted(live, lp.idx[pos])
                        kept.append(new_lp)
                loops = kept
                trig = _Trig(x[9:12])
            elif dead_count:
                # a finished sample flies on from its start, so that its numbers stay small
                # (sin and cos of huge angles are slow); it is not read any more
                ended = np.flatnonzero(dead >= 0) if dead_count < len(dead) else slice(None)
                for a, a0 in zip(x, x0, strict=True):
                    a[ended] = a0[ended]
                trig = _Trig(x[9:12])
            x = _rk4_step(f, t, x, h)
        duration = t_prev
        dead_all[orig], acc_all[:, orig], peak_all[:, orig] = dead, acc, peak
        dead, acc, peak = dead_all, acc_all, peak_all
        out = []
        for j in range(N):
            if dead[j] >= 0:
                out.append(unbounded(int(dead[j])))
                continue
            out.append(Outcome({a: math.sqrt(float(acc[i, j]) / duration)
                                for i, a in enumerate(AXES)},
                               {a: float(peak[i, j]) for i, a in enumerate(AXES)}, True, n))
        return out
