"""The observers of :mod:`smc_offboard.control.sosmc_hw`: Levant's robust exact differentiator
with a known input for the Euler rates (eqs H9-H11) and the translational observer of position,
velocity, an acceleration disturbance and the measured velocity's bias (eqs H13-H15b)."""

from __future__ import annotations

import math

from smc_offboard.control.saturation import clamp
from smc_offboard.core.frames import wrap_pi
from smc_offboard.core.types import Vec3


class RobustDifferentiator:
    """Estimate f' from samples of f, where f' = u + delta with u known and |delta'| <= L.

    Levant's first-order robust exact differentiator (RED) on the residual ``e = x - f``
    (eq H9) with Levant's gains (H10), discretised by implicit Euler, solved in closed form
    (H11): stable for any step, exact (e = 0, z = delta) once converged without noise.
    ``periodic`` wraps the residual to (-pi, pi] (yaw).
    """

    def __init__(self, lipschitz: float, lam1: float = 1.5, lam0: float = 1.1,
                 periodic: bool = False) -> None:
        self.k1 = lam1 * math.sqrt(lipschitz)
        self.k2 = lam0 * lipschitz
        self.periodic = periodic
        self.reset()

    def reset(self) -> None:
        self._x: float | None = None
        self.z = 0.0
        self._u = 0.0

    def update(self, f: float, u: float, dt: float) -> float:
        """One sample of f and of the known part u of f'; returns the estimate u + z of f'."""
        if self._x is None or not dt > 0.0:
            self._x, self._u = f, u
            return u + self.z
        w = self._x + dt * (0.5 * (self._u + u) + self.z) - f
        if self.periodic:
            w = wrap_pi(w)
        band = dt * dt * self.k2
        if abs(w) <= band:  # the set-valued sgn at e = 0: exact sliding
            e = 0.0
            self.z -= w / dt
        else:
            s = 1.0 if w > 0.0 else -1.0
            hk1 = dt * self.k1
            r = 0.5 * (-hk1 + math.sqrt(hk1 * hk1 + 4.0 * (abs(w) - band)))
            e = s * r * r
            self.z -= dt * self.k2 * s
        self._x = f + e
        self._u = u
        return u + self.z


#: distinct dt whose observer gains are kept (then forgotten at once)
PER_DT_CACHE = 1024

#: Bound on the observed bias of the measured velocity (H15b): EKF2 on PX4 SIH 0.1-0.4 m/s.
VEL_BIAS_MAX_M_S = 2.0


class TranslationObserver:
    """p' = v, v' = a + d, d' = 0 per ENU axis, with the known acceleration ``a`` of the last
    command; corrected by the measured position and velocity (eqs H13-H15).

    The velocity and the disturbance come from the measured velocity through a double pole at
    ``exp(-w_v dt)``, the position from the measured position through ``1 - exp(-w_p dt)``:
    at any step the error dynamics are those poles (stable for every dt > 0). With
    ``vel_bias_bw_rad_s`` = w_b > 0 the measured velocity's slow bias ``b`` is a state too
    (H15b), so that below ~w_b the velocity is the estimated position's derivative.
    """

    def __init__(self, pos_bw_rad_s: float, vel_bw_rad_s: Vec3, dist_max_m_s2: float,
                 vel_bias_bw_rad_s: float = 0.0) -> None:
        self.pos_bw, self.vel_bw, self.dist_max = pos_bw_rad_s, vel_bw_rad_s, dist_max_m_s2
        self.bias_gain = vel_bias_bw_rad_s**2  # k_b of H15b (1/s^2)
        self._dt = -1.0
        self._k: tuple[tuple[float, float, float], ...] = ()
        self._per_dt: dict[float, tuple[tuple[float, float, float], ...]] = {}
        self.reset()

    def reset(self) -> None:
        self.p: list[float] | None = None
        self.v = [0.0, 0.0, 0.0]
        self.d = [0.0, 0.0, 0.0]
        self.b = [0.0, 0.0, 0.0]  # slow bias of the measured velocity (H15b)

    def _gains(self, dt: float) -> tuple[tuple[float, float, float], ...]:
        """Per axis (k_p, k_v, k_d) of eqs H14-H15 for this step, kept per exact dt."""
        if dt != self._dt:
            k = self._per_dt.get(dt) if dt != 0.0 else None  # 0.0 and -0.0: one key
            if k is None:
                kp = 1.0 - math.exp(-self.pos_bw * dt)
                pv = [math.exp(-w * dt) for w in self.vel_bw]
                k = tuple((kp, 1.0 - q * q, (1.0 - q) ** 2 / dt) for q in pv)
                if len(self._per_dt) >= PER_DT_CACHE:
                    self._per_dt.clear()
                self._per_dt[dt] = k
            self._k = k
            self._dt = dt
        return self._k

    def update(self, pos: Vec3, vel: Vec3, acc: Vec3, dt: float) -> tuple[Vec3, Vec3]:
        """One measurement; ``acc`` is the known acceleration held since the last one."""
        if self.p is None or not dt > 0.0:
            self.p, self.v = list(pos), list(vel)
            return pos, vel
        gains = self._gains(dt)
        kb = self.bias_gain * dt
        half_dt2 = 0.5 * dt * dt
        p, v, d, b, dmax = self.p, self.v, self.d, self.b, self.dist_max
        for i in range(3):
            kp, kv, kd = gains[i]
            a = acc[i] + d[i]
            p_pred = p[i] + dt * v[i] + half_dt2 * a
            v_pred = v[i] + dt * a
            innov = vel[i] - b[i] - v_pred
            v[i] = v_pred + kv * innov
            d[i] = clamp(d[i] + kd * innov, -dmax, dmax)
            p[i] = p_pred + kp * (pos[i] - p_pred)
            if kb:
                b[i] = clamp(b[i] - kb * (pos[i] - p_pred), -VEL_BIAS_MAX_M_S, VEL_BIAS_MAX_M_S)
        return (p[0], p[1], p[2]), (v[0], v[1], v[2])
