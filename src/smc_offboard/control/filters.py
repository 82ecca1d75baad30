"""Discrete filters for the control laws, each stepped exactly for a held input.

* :class:`CommandFilter`: 2nd-order ``x'' = w^2 (u - x) - 2 zeta w x'``, giving a smooth
  reference and its first two derivatives (errata: flat mapping, "command filter").
* :class:`LowPass`: ``K / (T s + 1)`` of eq (46) with ``a = exp(-dt / T)``, stable for any
  T, including the paper's T < Ts/2 where forward Euler diverges.
"""

from __future__ import annotations

import math

_Mat2 = tuple[tuple[float, float], tuple[float, float]]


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


class CommandFilter:
    """Second-order low-pass on a reference: returns (x, x', x'') after each step."""

    def __init__(self, omega_rad_s: float, zeta: float) -> None:
        self.omega, self.zeta = omega_rad_s, zeta
        self._w2, self._2zw = omega_rad_s * omega_rad_s, 2.0 * zeta * omega_rad_s
        self._dt = -1.0
        self._ad: _Mat2 = ((1.0, 0.0), (0.0, 1.0))
        self._bd = (0.0, 0.0)
        self.reset(None)

    def reset(self, value: float | None) -> None:
        """Forget the state; the next :meth:`update` starts at rest on its input (or ``value``)."""
        self._x = value
        self._v = 0.0

    def _discretise(self, dt: float) -> None:
        w, z = self.omega, self.zeta
        # augmented [[A, B], [0, 0]] with A = [[0, 1], [-w^2, -2 z w]], B = [0, w^2]
        e = _expm([[0.0, dt, 0.0], [-w * w * dt, -2.0 * z * w * dt, w * w * dt],
                   [0.0, 0.0, 0.0]])
        self._ad = ((e[0][0], e[0][1]), (e[1][0], e[1][1]))
        self._bd = (e[0][2], e[1][2])
        self._dt = dt

    def coefficients(self, dt: float) -> tuple[_Mat2, tuple[float, float]]:
        """(A_d, B_d) of the step ``[x, x']_k+1 = A_d [x, x']_k + B_d u_k`` for ``dt``."""
        if dt != self._dt:
            self._discretise(dt)
        return self._ad, self._bd

    def update(self, u: float, dt: float) -> tuple[float, float, float]:
        if self._x is None:
            self._x, self._v = u, 0.0
            return u, 0.0, 0.0
        if dt != self._dt:
            self._discretise(dt)
        (a00, a01), (a10, a11) = self._ad
        b0, b1 = self._bd
        x, v = self._x, self._v
        self._x = nx = a00 * x + a01 * v + b0 * u
        self._v = nv = a10 * x + a11 * v + b1 * u
        return nx, nv, self._w2 * (u - nx) - self._2zw * nv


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
        self.y = self._a * self.y + self.gain * (1.0 - self._a) * u
        return self.y
