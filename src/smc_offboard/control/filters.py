"""Discrete filters for the control laws, each stepped exactly for a held input.

* :class:`CommandFilter`: 2nd-order ``x'' = w^2 (u - x) - 2 zeta w x'``, giving a smooth
  reference and its first two derivatives (errata: flat mapping, "command filter").
* :class:`LowPass`: ``K / (T s + 1)`` of eq (46) with ``a = exp(-dt / T)``, stable for any
  T, including the paper's T < Ts/2 where forward Euler diverges.
"""

from __future__ import annotations

import functools
import math

_Mat2 = tuple[tuple[float, float], tuple[float, float]]
#: One step of a :class:`CommandFilter`: (a00, a01, a10, a11, b0, b1, w^2, 2 zeta w).
FilterStep = tuple[float, float, float, float, float, float, float, float]


def command_filter_step(k: FilterStep, x: float, v: float, u: float) -> tuple[
        float, float, float]:
    """(x, x', x'') after one exact step of :class:`CommandFilter` from (x, x') on input u."""
    a00, a01, a10, a11, b0, b1, w2, two_zw = k
    nx = a00 * x + a01 * v + b0 * u
    nv = a10 * x + a11 * v + b1 * u
    return nx, nv, w2 * (u - nx) - two_zw * nv


def low_pass_step(a: float, gain: float, y: float, u: float) -> float:
    """One exact step of :class:`LowPass` with pole ``a``."""
    return a * y + gain * (1.0 - a) * u


def _expm(a: list[list[float]]) -> list[list[float]]:
    """Matrix exponential by scaling and squaring with a Taylor series (small matrices)."""
    n = len(a)
    norm = max(sum(abs(v) for v in row) for row in a)
    squarings = max(0, int(math.ceil(math.log2(norm))) + 1) if norm > 0.5 else 0
    s = 2.0**-squarings
    m = [[v * s for v in row] for row in a]
    result = [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]
    term = [row[:] for row in result]
    for k in range(1, 20):
        term = [[sum(term[i][p] * m[p][j] for p in range(n)) / k for j in range(n)]
                for i in range(n)]
        result = [[result[i][j] + term[i][j] for j in range(n)] for i in range(n)]
    for _ in range(squarings):
        result = [[sum(result[i][p] * result[p][j] for p in range(n)) for j in range(n)]
                  for i in range(n)]
    return result


#: distinct (omega, zeta, dt) kept: a flight's dt are a few ms-steps' float differences (~100)
_CACHE_SIZE = 1024


#: (A_d, B_d, what :func:`command_filter_step` takes) of one (omega, zeta, dt)
_Discretised = tuple[_Mat2, tuple[float, float], FilterStep]


@functools.lru_cache(maxsize=_CACHE_SIZE)
def _cached_discretisation(omega: float, zeta: float, dt: float) -> _Discretised:
    """:class:`CommandFilter`'s step for ``dt``: the exponential of the augmented
    ``[[A, B], [0, 0]] dt``, A = [[0, 1], [-w^2, -2 z w]], B = [0, w^2]."""
    w, z = omega, zeta
    e = _expm([[0.0, dt, 0.0], [-w * w * dt, -2.0 * z * w * dt, w * w * dt],
               [0.0, 0.0, 0.0]])
    return (((e[0][0], e[0][1]), (e[1][0], e[1][1])), (e[0][2], e[1][2]),
            (e[0][0], e[0][1], e[1][0], e[1][1], e[0][2], e[1][2], w * w, 2.0 * z * w))


def _discretisation(omega: float, zeta: float, dt: float) -> _Discretised:
    """:func:`_cached_discretisation`, cached per exact (omega, zeta, dt) (a dt that changes
    at every step costs a lookup, not a matrix exponential); a zero dt is not cached, since
    0.0 and -0.0 are one key but give coefficients of different signs."""
    if dt == 0.0:
        return _cached_discretisation.__wrapped__(omega, zeta, dt)
    return _cached_discretisation(omega, zeta, dt)


class CommandFilter:
    """Second-order low-pass on a reference: returns (x, x', x'') after each step."""

    def __init__(self, omega_rad_s: float, zeta: float) -> None:
        self.omega, self.zeta = omega_rad_s, zeta
        self._w2, self._2zw = omega_rad_s * omega_rad_s, 2.0 * zeta * omega_rad_s
        self._dt = -1.0
        self._ad: _Mat2 = ((1.0, 0.0), (0.0, 1.0))
        self._bd = (0.0, 0.0)
        self._step: FilterStep = (1.0, 0.0, 0.0, 1.0, 0.0, 0.0, self._w2, self._2zw)
        self.reset(None)

    def reset(self, value: float | None) -> None:
        """Forget the state; the next :meth:`update` starts at rest on its input (or ``value``)."""
        self._x = value
        self._v = 0.0

    def _discretise(self, dt: float) -> None:
        self._ad, self._bd, self._step = _discretisation(self.omega, self.zeta, dt)
        self._dt = dt

    def coefficients(self, dt: float) -> tuple[_Mat2, tuple[float, float]]:
        """(A_d, B_d) of the step ``[x, x']_k+1 = A_d [x, x']_k + B_d u_k`` for ``dt``."""
        if dt != self._dt:
            self._discretise(dt)
        return self._ad, self._bd

    def step_coefficients(self, dt: float) -> FilterStep:
        """What :func:`command_filter_step` takes for ``dt``."""
        if dt != self._dt:
            self._discretise(dt)
        return self._step

    def update(self, u: float, dt: float) -> tuple[float, float, float]:
        if self._x is None:
            self._x, self._v = u, 0.0
            return u, 0.0, 0.0
        if dt != self._dt:
            self._discretise(dt)
        out = command_filter_step(self._step, self._x, self._v, u)
        self._x, self._v = out[0], out[1]
        return out


class LowPass:
    """G(s) = K / (T s + 1), ZOH-exact: y_k+1 = a y_k + K (1 - a) u_k, a = exp(-dt / T);
    T = 0 is a pure gain K."""

    def __init__(self, gain: float, time_constant_s: float) -> None:
        self.gain, self.time_constant_s = gain, time_constant_s
        self.y = 0.0
        self._dt = -1.0
        self._a = 0.0

    def reset(self, y: float = 0.0) -> None:
        self.y = y

    def pole(self, dt: float) -> float:
        """a = exp(-dt / T) of the step (0 for T = 0)."""
        return math.exp(-dt / self.time_constant_s) if self.time_constant_s > 0 else 0.0

    def update(self, u: float, dt: float) -> float:
        if dt != self._dt:
            self._a = self.pole(dt)
            self._dt = dt
        self.y = low_pass_step(self._a, self.gain, self.y, u)
        return self.y
