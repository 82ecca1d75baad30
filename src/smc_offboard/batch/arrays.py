"""Array forms, over the sample axis, of the few scalar functions that branch per value.

Everything else the batch engine computes calls the scalar code itself with numpy arrays
(:func:`smc_offboard.model.dynamics.derivatives`, :func:`~smc_offboard.model.integrator.rk4_step`,
:mod:`smc_offboard.model.allocation`, :mod:`smc_offboard.control.attitude_solve`). The functions
here repeat their scalar originals operation for operation (same order, same rounding), with
``np.where`` for the branches, so that each sample's value is the scalar one bit for bit
(``tests/test_batch.py`` checks each against its original). Only sin, cos, sqrt, fmod, the
four operations, ``np.float_power`` (libm's pow, as Python's ``**``) and ``math.atan2``
(libm's, mapped over the values or in a loop compiled by numba) are used: numpy's SIMD
``power``, ``arctan2`` and ``exp`` round differently from libm.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from smc_offboard.core.params import VehicleParams
from smc_offboard.model import allocation
from smc_offboard.model.mixer import _MAX_FULL_SCALES, YAW_THRUST_SHARE

Arr = np.ndarray
Arr4 = tuple[Arr, Arr, Arr, Arr]

#: Scalar functions called with arrays (their hints say float).
inverse: Any = allocation.inverse
forward: Any = allocation.forward


class VehicleArrays:
    """A :class:`~smc_offboard.core.params.VehicleParams` per sample: the same attribute names,
    each an array of shape (N,), so scalar code that reads a vehicle's attributes
    (:mod:`smc_offboard.model.allocation`, :mod:`smc_offboard.control.attitude_solve`) runs
    on it."""

    def __init__(self, vehicles: Sequence[VehicleParams]) -> None:
        for f in dataclasses.fields(VehicleParams):
            setattr(self, f.name, np.array([getattr(v, f.name) for v in vehicles], dtype=float))
        #: Omega_max^2 as the mixer computes it.
        self.top = self.omega_max_rad_s * self.omega_max_rad_s
        self._limits: tuple[Arr, Arr, Arr, Arr] | None = None

    def mixer_limits(self) -> tuple[Arr, Arr, Arr, Arr]:
        """The mixer's clamps of T, roll-pitch and yaw demands and its yaw room
        (:func:`smc_offboard.model.mixer.mix`), computed once."""
        if self._limits is None:
            top, b = self.top, self.thrust_coeff_n_s2
            self._limits = (_MAX_FULL_SCALES * 4.0 * b * top,
                            _MAX_FULL_SCALES * b * self.arm_length_m * top,
                            _MAX_FULL_SCALES * 2.0 * self.drag_coeff_nm_s2 * top,
                            YAW_THRUST_SHARE * top)
        return self._limits

    def __getattr__(self, name: str) -> Any:  # for type checkers: attributes set above
        raise AttributeError(name)

    def subset(self, idx: Arr) -> VehicleArrays:
        out = object.__new__(VehicleArrays)
        for k, v in vars(self).items():
            setattr(out, k, None if v is None else (
                tuple(a[idx] for a in v) if isinstance(v, tuple) else v[idx]))
        return out


def col(values: Sequence[float]) -> Arr:
    """One number per sample as a float array."""
    return np.array(values, dtype=float)


def _atan2_into(y: Arr, x: Arr, out: Arr) -> None:
    """``out[i] = math.atan2(y[i], x[i])``: the loop numba compiles (:func:`compiled_atan2`)."""
    for i in range(out.size):
        out[i] = math.atan2(y[i], x[i])


@functools.cache
def compiled_atan2() -> Callable[[Arr, Arr, Arr], None] | None:
    """:func:`_atan2_into` compiled by numba (the ``campaign`` extra), or None without it.
    numba's ``math.atan2`` is a call to libm's ``atan2``, as Python's is, so the values are the
    same; imported and compiled on first use (about 0.6 s once per process)."""
    try:
        import numba  # type: ignore[import-untyped,unused-ignore]
    except ImportError:
        return None
    return numba.njit(_atan2_into, cache=False)  # type: ignore[no-any-return]


def atan2(y: Arr, x: Arr) -> Arr:
    """``math.atan2`` elementwise: libm's atan2 itself, in a compiled loop when numba is
    installed (about 5x faster), else mapped over the values (about 1.5x faster than the
    argument of numpy's complex log, which also takes the modulus' log)."""
    yb, xb = np.broadcast_arrays(y, x)
    loop = compiled_atan2()
    if loop is not None:
        out = np.empty(yb.shape)
        loop(np.ascontiguousarray(yb, dtype=float).ravel(),
             np.ascontiguousarray(xb, dtype=float).ravel(), out.reshape(-1))
        return out
    return np.fromiter(map(math.atan2, yb.ravel().tolist(), xb.ravel().tolist()), float,
                       yb.size).reshape(yb.shape)


def _sincos_into(a: Arr, s: Arr, c: Arr) -> None:
    """``s[i], c[i] = math.sin(a[i]), math.cos(a[i])``: the loop numba compiles
    (:func:`compiled_sincos`; LLVM makes the pair one call of libm's ``sincos``, whose values
    are its ``sin``'s and ``cos``'s)."""
    for i in range(a.size):
        s[i] = math.sin(a[i])
        c[i] = math.cos(a[i])


@functools.cache
def compiled_sincos() -> Callable[[Arr, Arr, Arr], None] | None:
    """:func:`_sincos_into` compiled by numba, or None without it (as :func:`compiled_atan2`)."""
    try:
        import numba  # type: ignore[import-untyped,unused-ignore]
    except ImportError:
        return None
    return numba.njit(_sincos_into, cache=False)  # type: ignore[no-any-return]


def sincos(a: Any) -> tuple[Any, Any]:
    """``(np.sin(a), np.cos(a))``, the same values (libm's): for a float array of one axis in
    one compiled loop where numba is installed (about 2x faster), else numpy's."""
    loop = compiled_sincos()
    if loop is None or not isinstance(a, np.ndarray) or a.ndim != 1 or a.dtype != np.float64:
        return np.sin(a), np.cos(a)
    s, c = np.empty(a.shape), np.empty(a.shape)
    loop(a, s, c)
    return s, c


def wrap_pi(a: Arr) -> Arr:
    """:func:`smc_offboard.core.frames.wrap_pi` elementwise."""
    w = np.fmod(a + math.pi, 2.0 * math.pi)
    w = np.where(w <= 0.0, w + 2.0 * math.pi, w)
    return w - math.pi


def rotor_speed_sum(omega_sq: Arr4) -> Arr:
    """:func:`smc_offboard.model.allocation.rotor_speed_sum` elementwise."""
    r1, r2, r3, r4 = (np.where(s > 0.0, np.sqrt(np.maximum(s, 0.0)), 0.0) for s in omega_sq)
    return r2 + r4 - r1 - r3


def _clamp(v: Arr, lim: Arr) -> Arr:
    """The mixer's ``_clamp`` for lim > 0 (NaN stays NaN, -0.0 stays -0.0, as there)."""
    return np.minimum(np.maximum(v, -lim), lim)


def _min4(a: Arr4) -> Arr:
    return np.minimum(np.minimum(np.minimum(a[0], a[1]), a[2]), a[3])


def _max4(a: Arr4) -> Arr:
    return np.maximum(np.maximum(np.maximum(a[0], a[1]), a[2]), a[3])


def mix(thrust_n: Arr, tx: Arr, ty: Arr, tz: Arr, p: VehicleArrays) -> Arr4:
    """:func:`smc_offboard.model.mixer.mix` elementwise (finite inputs): Omega^2 per rotor."""
    top = p.top
    ideal = inverse((thrust_n, tx, ty, tz), p)
    sat = ~((_min4(ideal) >= 0.0) & (_max4(ideal) <= top))
    count = int(np.count_nonzero(sat))
    if count == 0:
        return ideal
    if 2 * count > len(sat):  # mostly saturated: all of them, then keep the unsaturated
        out = _mix_saturated(thrust_n, tx, ty, tz, p)
        return tuple(np.where(sat, o, a) for o, a in zip(out, ideal, strict=True))  # type: ignore[return-value]
    idx = np.flatnonzero(sat)
    out = _mix_saturated(thrust_n[idx], tx[idx], ty[idx], tz[idx], p.subset(idx))
    full = tuple(a.copy() for a in ideal)
    for f, o in zip(full, out, strict=True):
        f[idx] = o
    return full  # type: ignore[return-value]


def _mix_saturated(thrust_n: Arr, tx: Arr, ty: Arr, tz: Arr, p: VehicleArrays) -> Arr4:
    top = p.top
    b = p.thrust_coeff_n_s2
    zero = np.zeros_like(thrust_n)
    lim_t, lim_rp, lim_y, room = p.mixer_limits()
    rp = inverse((zero, _clamp(tx, lim_rp), _clamp(ty, lim_rp), zero),
                            p)
    hi_rp, lo_rp = _max4(rp), _min4(rp)
    spread = hi_rp - lo_rp
    over = spread > top
    if over.any():
        k = top / np.where(over, spread, 1.0)
        rp = tuple(np.where(over, 0.0 + k * r, r) for r in rp)
        hi_rp, lo_rp = _max4(rp), _min4(rp)
    base = np.minimum(np.maximum(_clamp(thrust_n, lim_t) / (4.0 * b), -lo_rp), top - hi_rp)
    yaw = inverse((zero, zero, zero, _clamp(tz, lim_y)), p)
    base_lo, base_hi = base - room, base + room

    def collective_range(k: Any) -> tuple[Arr, Arr]:
        d = tuple(r + k * y for r, y in zip(rp, yaw, strict=True))
        return np.maximum(-_min4(d), base_lo), np.minimum(top - _max4(d), base_hi)

    k = np.ones_like(thrust_n)
    lo, hi = collective_range(1.0)
    need = np.flatnonzero(lo > hi)
    if len(need):
        k[need] = _bisect_share(np.array(rp)[:, need], np.array(yaw)[:, need], base_lo[need],
                                top[need], base_hi[need])
        lo, hi = collective_range(k)  # the others' k is still 1
    c = np.minimum(np.maximum(base, lo), hi)
    return tuple(np.minimum(np.maximum(c + (r + k * y), 0.0), top)
                 for r, y in zip(rp, yaw, strict=True))


def _bisect_share(rp: Arr, yaw: Arr, base_lo: Arr, top: Arr, base_hi: Arr) -> Arr:
    """The mixer's bisection for the largest feasible yaw share, on rotor x sample arrays (the
    four rotors in one operation; min and max of the four are exact in any order)."""
    a, z = np.zeros(rp.shape[1]), np.ones(rp.shape[1])
    d = np.empty_like(rp)
    for _ in range(40):
        mid = 0.5 * (a + z)
        np.multiply(mid, yaw, out=d)
        d += rp
        ok = np.maximum(-d.min(axis=0), base_lo) <= np.minimum(top - d.max(axis=0), base_hi)
        a, z = np.where(ok, mid, a), np.where(ok, z, mid)
    return a
