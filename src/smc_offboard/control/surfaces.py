"""Sliding surfaces of one channel and the reaching law.

Second order (eq 27): ``sigma = e' + c sig(e)`` with ``sig(e) = |e|^1/2 sgn(e)``, regularised as
``sig(e) = e (e^2 + delta^2)^(-1/4)`` (errata, numerical traps) so that the equivalent
control ``-c sig'(e) e'``, with ``sig'(e) = (e^2/2 + delta^2)(e^2 + delta^2)^(-5/4)``
(eq 34: ``c e' / (2|e|^1/2)`` for delta = 0), stays finite where e crosses zero.
First order (FOSMC of [31]): ``sigma = e' + lambda e``. Both use the reaching law
``sigma' = -beta sgn(sigma)`` (eqs 30, 43).
"""

from __future__ import annotations

from dataclasses import dataclass


def sgn(x: float) -> float:
    """Signum with sgn(0) = 0."""
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


def sig_half(e: float, delta: float) -> float:
    """Regularised ``|e|^1/2 sgn(e)``; exact for delta = 0."""
    return e * (e * e + delta * delta) ** -0.25 if (e != 0.0 or delta != 0.0) else 0.0


def sig_half_slope(e: float, delta: float) -> float:
    """d/de of :func:`sig_half`; ``1 / (2 |e|^1/2)`` for delta = 0 (needs delta > 0 at e = 0)."""
    r = e * e + delta * delta
    return (0.5 * e * e + delta * delta) * r**-1.25


def surface_terms(linear: bool, c: float, delta: float, e: float, e_dot: float) -> tuple[
        float, float, float]:
    """(sigma, e''_eq, e'_manifold) of one channel: ``sigma = e' + c e`` (FOSMC, ``c`` its
    lambda) or ``sigma = e' + c sig(e)`` (27) regularised by ``delta``; ``e''_eq`` holds
    sigma' = 0 (``-c sig'(e) e'``, eqs 34, 41) and ``e'_manifold`` is e' on sigma = 0
    (``-c sig(e)``). :func:`sig_half` and :func:`sig_half_slope` with the power computed once;
    plain arithmetic, so the compiled loop (:mod:`smc_offboard.sim.compiled`) runs it too."""
    if linear:
        return e_dot + c * e, -c * e_dot, -c * e
    d2 = delta * delta
    r = e * e + d2
    q = r**-0.25  # r > 0: delta > 0 (the loader's bound)
    return e_dot + c * e * q, -c * (0.5 * e * e + d2) * (q / r) * e_dot, -c * (e * q)


@dataclass(frozen=True, slots=True)
class SecondOrderSurface:
    """sigma = e' + c sig(e) (eq 27, 40); ``delta`` > 0 regularises sig at e = 0."""

    c: float
    delta: float

    def evaluate(self, e: float, e_dot: float) -> tuple[float, float]:
        """(sigma, e''_eq): the sliding variable (27) and the e'' that holds sigma' = 0,
        ``-c sig'(e) e'`` (eqs 34, 41)."""
        sigma, u_eq, _ = surface_terms(False, self.c, self.delta, e, e_dot)
        return sigma, u_eq

    def manifold_rate(self, e: float) -> float:
        """e' on the manifold sigma = 0: ``-c sig(e)``."""
        return -self.c * sig_half(e, self.delta)

    def for_period(self, dt: float) -> SecondOrderSurface:
        """The surface for a control held over ``dt``: ``delta >= (c dt)^2``.

        Near e = 0 the regularised surface is linear with slope ``c / sqrt(delta)``, and so is
        the velocity feedback of the equivalent control; with a zero-order hold that loop is
        stable only while slope * dt stays below 2. The floor keeps it at most 1: no change at
        the paper's 1 ms (and at 250 Hz) with the paper's gains; at 50 Hz it widens delta_z
        from 1 cm to 11.6 cm.
        """
        floor = (self.c * dt) ** 2
        return self if self.delta >= floor else SecondOrderSurface(self.c, floor)


@dataclass(frozen=True, slots=True)
class LinearSurface:
    """sigma = e' + lambda e (FOSMC of [31])."""

    lam: float

    def evaluate(self, e: float, e_dot: float) -> tuple[float, float]:
        """(sigma, e''_eq) = (e' + lambda e, -lambda e')."""
        return e_dot + self.lam * e, -self.lam * e_dot

    def manifold_rate(self, e: float) -> float:
        return -self.lam * e

    def for_period(self, dt: float) -> LinearSurface:
        return self


Surface = SecondOrderSurface | LinearSurface
