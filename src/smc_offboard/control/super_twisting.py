"""The super-twisting reaching law of :mod:`smc_offboard.control.sosmc_hw` with a boundary
layer and conditional integration (eqs H4-H6)."""

from __future__ import annotations

import math

from smc_offboard.control.saturation import clamp


def sig(x: float, eps: float) -> float:
    """|x|^1/2 sgn x, regularised as x (x^2 + eps^2)^(-1/4) (exact for eps = 0)."""
    return x * (x * x + eps * eps) ** -0.25 if (x != 0.0 or eps != 0.0) else 0.0


def sgn(x: float, eps: float) -> float:
    """sgn x, regularised as x (x^2 + eps^2)^(-1/2) (exact for eps = 0, sgn 0 = 0)."""
    if eps == 0.0:
        return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)
    return x / math.sqrt(x * x + eps * eps)


def sta_control(k1: float, v: float, sigma: float, eps: float) -> float:
    """u = -k1 sig_eps(sigma) + v (H4)."""
    return -k1 * sig(sigma, eps) + v


def sta_integrate(k1: float, k2: float, v_max: float, v: float, sigma: float, eps: float,
                  dt: float, blocked: float) -> float:
    """v after one step of v' = -k2 sgn_eps(sigma) (H5), held where the step pushes further into
    a limit (``blocked`` +1: output at its upper limit, -1: lower, 0: none) or while reaching,
    and kept within +-v_max (H6)."""
    if k1 * abs(sig(sigma, eps)) > v_max:
        return v  # reaching: the proportional term alone exceeds any disturbance v may hold
    dv = -k2 * sgn(sigma, eps) * dt
    if dv * blocked > 0.0:
        return v
    return clamp(v + dv, -v_max, v_max)


class SuperTwisting:
    """u = -k1 sig(sigma) + v, v' = -k2 sgn(sigma), |v| <= v_max (eqs H4-H6)."""

    def __init__(self, lipschitz: float, k1_factor: float, k2_factor: float, layer: float,
                 v_max: float) -> None:
        self.k1 = k1_factor * math.sqrt(lipschitz)
        self.k2 = k2_factor * lipschitz
        self.layer = layer
        self.v_max = v_max
        self.v = 0.0

    def reset(self) -> None:
        self.v = 0.0

    def layer_for(self, dt: float) -> float:
        """eps >= (k1 dt)^2: the linear gain k1 / sqrt(eps) inside the layer stays <= 1/dt."""
        return max(self.layer, (self.k1 * dt) ** 2)

    def control(self, sigma: float, eps: float) -> float:
        return sta_control(self.k1, self.v, sigma, eps)

    def integrate(self, sigma: float, eps: float, dt: float, blocked: float) -> None:
        """v += -k2 sgn(sigma) dt unless the step pushes further into a limit: ``blocked`` is
        +1 (output at its upper limit), -1 (lower) or 0 (:func:`sta_integrate`)."""
        self.v = sta_integrate(self.k1, self.k2, self.v_max, self.v, sigma, eps, dt, blocked)
