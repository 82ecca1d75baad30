"""Fixed-step classic Runge-Kutta (RK4) with the input held over the step (zero-order hold).

The 12-state plant takes an unrolled path (the same operations as the general one, written
out: no per-element loop), which is most of a simulator step's cost. Plain arithmetic, so the
states may also be numpy arrays of shape (N,) (:mod:`smc_offboard.batch`), and ``args`` are
passed on to ``f`` (so that ``f`` needs no closure: :mod:`smc_offboard.sim.compiled` compiles
this function with a compiled ``f``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

State = list[Any]


def rk4_step(f: Callable[..., Sequence[Any]], t: float, x: Sequence[Any], h: float,
             *args: Any) -> State:
    """One RK4 step of x' = f(t, x, *args) from t to t + h."""
    if len(x) == 12:
        return rk4_step12(f, t, x, h, *args)
    h2 = 0.5 * h
    k1 = f(t, x, *args)
    k2 = f(t + h2, [a + h2 * b for a, b in zip(x, k1)], *args)
    k3 = f(t + h2, [a + h2 * b for a, b in zip(x, k2)], *args)
    k4 = f(t + h, [a + h * b for a, b in zip(x, k3)], *args)
    h6 = h / 6.0
    return [a + h6 * (p + 2.0 * (q + r) + s) for a, p, q, r, s in zip(x, k1, k2, k3, k4)]


def rk4_step12(f: Callable[..., Sequence[Any]], t: float, x: Sequence[Any], h: float,
               *args: Any) -> State:
    """:func:`rk4_step` for 12 states, unrolled; ``f`` is given each stage as a tuple (in the
    compiled loop a list would be an allocation and reference counts each time)."""
    h2 = 0.5 * h
    x0, x1, x2, x3, x4, x5, x6, x7, x8, x9, x10, x11 = x
    a0, a1, a2, a3, a4, a5, a6, a7, a8, a9, a10, a11 = f(
        t, (x0, x1, x2, x3, x4, x5, x6, x7, x8, x9, x10, x11), *args)
    b0, b1, b2, b3, b4, b5, b6, b7, b8, b9, b10, b11 = f(t + h2, (
        x0 + h2 * a0, x1 + h2 * a1, x2 + h2 * a2, x3 + h2 * a3, x4 + h2 * a4, x5 + h2 * a5,
        x6 + h2 * a6, x7 + h2 * a7, x8 + h2 * a8, x9 + h2 * a9, x10 + h2 * a10,
        x11 + h2 * a11), *args)
    c0, c1, c2, c3, c4, c5, c6, c7, c8, c9, c10, c11 = f(t + h2, (
        x0 + h2 * b0, x1 + h2 * b1, x2 + h2 * b2, x3 + h2 * b3, x4 + h2 * b4, x5 + h2 * b5,
        x6 + h2 * b6, x7 + h2 * b7, x8 + h2 * b8, x9 + h2 * b9, x10 + h2 * b10,
        x11 + h2 * b11), *args)
    d0, d1, d2, d3, d4, d5, d6, d7, d8, d9, d10, d11 = f(t + h, (
        x0 + h * c0, x1 + h * c1, x2 + h * c2, x3 + h * c3, x4 + h * c4, x5 + h * c5,
        x6 + h * c6, x7 + h * c7, x8 + h * c8, x9 + h * c9, x10 + h * c10,
        x11 + h * c11), *args)
    h6 = h / 6.0
    return [x0 + h6 * (a0 + 2.0 * (b0 + c0) + d0), x1 + h6 * (a1 + 2.0 * (b1 + c1) + d1),
            x2 + h6 * (a2 + 2.0 * (b2 + c2) + d2), x3 + h6 * (a3 + 2.0 * (b3 + c3) + d3),
            x4 + h6 * (a4 + 2.0 * (b4 + c4) + d4), x5 + h6 * (a5 + 2.0 * (b5 + c5) + d5),
            x6 + h6 * (a6 + 2.0 * (b6 + c6) + d6), x7 + h6 * (a7 + 2.0 * (b7 + c7) + d7),
            x8 + h6 * (a8 + 2.0 * (b8 + c8) + d8), x9 + h6 * (a9 + 2.0 * (b9 + c9) + d9),
            x10 + h6 * (a10 + 2.0 * (b10 + c10) + d10),
            x11 + h6 * (a11 + 2.0 * (b11 + c11) + d11)]
