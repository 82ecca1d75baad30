"""Fixed-step classic Runge-Kutta (RK4) with the input held over the step (zero-order hold)."""

from __future__ import annotations

from collections.abc import Callable, Sequence

State = list[float]


def rk4_step(f: Callable[[float, Sequence[float]], Sequence[float]], t: float,
             x: Sequence[float], h: float) -> State:
    """One RK4 step of x' = f(t, x) from t to t + h."""
    h2 = 0.5 * h
    k1 = f(t, x)
    k2 = f(t + h2, [a + h2 * b for a, b in zip(x, k1)])
    k3 = f(t + h2, [a + h2 * b for a, b in zip(x, k2)])
    k4 = f(t + h, [a + h * b for a, b in zip(x, k3)])
    h6 = h / 6.0
    return [a + h6 * (p + 2.0 * (q + r) + s) for a, p, q, r, s in zip(x, k1, k2, k3, k4)]
