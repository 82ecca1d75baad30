"""The observers of :mod:`smc_offboard.control.sosmc_hw`: Levant's robust exact differentiator
with a known input for the Euler rates (eqs H9-H11) and the translational observer of position,
velocity, an acceleration disturbance and the measured velocity's bias (eqs H13-H15b)."""

from __future__ import annotations

import math
from typing import NamedTuple

from smc_offboard.control.saturation import clamp
from smc_offboard.core.frames import wrap_pi
from smc_offboard.core.types import Vec3


class RedState(NamedTuple):
    """What :func:`red_step` carries: x (once started), z, the last known input u."""

    started: bool
    x: float
    z: float
    u: float


def red_step(k1: float, k2: float, periodic: bool, st: RedState, f: float, u: float,
             dt: float) -> tuple[RedState, float]:
    """(H9-H11) One sample f and known input u of :class:`RobustDifferentiator`: its next
    state and the estimate u + z of f'."""
    if not st.started or not dt > 0.0:
        return RedState(True, f, st.z, u), u + st.z
    z = st.z
    w = st.x + dt * (0.5 * (st.u + u) + z) - f
    if periodic:
        w = wrap_pi(w)
    band = dt * dt * k2
    if abs(w) <= band:  # the set-valued sgn at e = 0: exact sliding
        e = 0.0
        z -= w / dt
    else:
        s = 1.0 if w > 0.0 else -1.0
        hk1 = dt * k1
        r = 0.5 * (-hk1 + math.sqrt(hk1 * hk1 + 4.0 * (abs(w) - band)))
        e = s * r * r
        z -= dt * k2 * s
    return RedState(True, f + e, z, u), u + z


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

    def state(self) -> RedState:
        """The state :func:`red_step` takes."""
        return RedState(self._x is not None, 0.0 if self._x is None else self._x, self.z,
                        self._u)

    def set_state(self, st: RedState) -> None:
        self._x = st.x if st.started else None
        self.z, self._u = st.z, st.u

    def update(self, f: float, u: float, dt: float) -> float:
        """One sample of f and of the known part u of f'; returns the estimate u + z of f'."""
        st, out = red_step(self.k1, self.k2, self.periodic, self.state(), f, u, dt)
        self.set_state(st)
        return out


#: distinct dt whose observer gains are kept (then forgotten at once)
PER_DT_CACHE = 1024

#: Bound on the observed bias of the measured velocity (H15b): EKF2 on PX4 SIH 0.1-0.4 m/s.
VEL_BIAS_MAX_M_S = 2.0


class TranslationState(NamedTuple):
    """What :func:`translation_step` carries: p (once started), v, d, b per ENU axis."""

    started: bool
    p: Vec3
    v: Vec3
    d: Vec3
    b: Vec3


#: (k_p, k_v, k_d) of eqs H14-H15 per ENU axis, for one dt
AxisGains = tuple[tuple[float, float, float], tuple[float, float, float],
                  tuple[float, float, float]]


def _axis(k: tuple[float, float, float], kb: float, dmax: float, p: float, v: float, d: float,
          b: float, pos: float, vel: float, acc: float, dt: float, half_dt2: float) -> tuple[
        float, float, float, float]:
    """(H13-H15b) One axis of :func:`translation_step`: (p, v, d, b) after the measurement."""
    kp, kv, kd = k
    a = acc + d
    p_pred = p + dt * v + half_dt2 * a
    v_pred = v + dt * a
    innov = vel - b - v_pred
    v = v_pred + kv * innov
    d = clamp(d + kd * innov, -dmax, dmax)
    p = p_pred + kp * (pos - p_pred)
    if kb:
        b = clamp(b - kb * (pos - p_pred), -VEL_BIAS_MAX_M_S, VEL_BIAS_MAX_M_S)
    return p, v, d, b


def translation_step(k: AxisGains, bias_gain: float, dmax: float, st: TranslationState,
                     pos: Vec3, vel: Vec3, acc: Vec3, dt: float) -> tuple[
        TranslationState, Vec3, Vec3]:
    """One measurement of :class:`TranslationObserver` with the gains ``k`` of ``dt``: the next
    state, the observed position and velocity (the measured ones at the first)."""
    if not st.started or not dt > 0.0:
        return TranslationState(True, pos, vel, st.d, st.b), pos, vel
    kb = bias_gain * dt
    half_dt2 = 0.5 * dt * dt
    p, v, d, b = st.p, st.v, st.d, st.b
    p0, v0, d0, b0 = _axis(k[0], kb, dmax, p[0], v[0], d[0], b[0], pos[0], vel[0], acc[0], dt,
                           half_dt2)
    p1, v1, d1, b1 = _axis(k[1], kb, dmax, p[1], v[1], d[1], b[1], pos[1], vel[1], acc[1], dt,
                           half_dt2)
    p2, v2, d2, b2 = _axis(k[2], kb, dmax, p[2], v[2], d[2], b[2], pos[2], vel[2], acc[2], dt,
                           half_dt2)
    p_new, v_new = (p0, p1, p2), (v0, v1, v2)
    return TranslationState(True, p_new, v_new, (d0, d1, d2), (b0, b1, b2)), p_new, v_new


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
        self._k: AxisGains = ((0.0, 0.0, 0.0),) * 3  # type: ignore[assignment]
        self._per_dt: dict[float, AxisGains] = {}
        self.reset()

    def reset(self) -> None:
        self.p: list[float] | None = None
        self.v = [0.0, 0.0, 0.0]
        self.d = [0.0, 0.0, 0.0]
        self.b = [0.0, 0.0, 0.0]  # slow bias of the measured velocity (H15b)

    def _gains(self, dt: float) -> AxisGains:
        """Per axis (k_p, k_v, k_d) of eqs H14-H15 for this step, kept per exact dt."""
        if dt != self._dt:
            k = self._per_dt.get(dt) if dt != 0.0 else None  # 0.0 and -0.0: one key
            if k is None:
                kp = 1.0 - math.exp(-self.pos_bw * dt)
                q0, q1, q2 = (math.exp(-w * dt) for w in self.vel_bw)
                k = ((kp, 1.0 - q0 * q0, (1.0 - q0) ** 2 / dt),
                     (kp, 1.0 - q1 * q1, (1.0 - q1) ** 2 / dt),
                     (kp, 1.0 - q2 * q2, (1.0 - q2) ** 2 / dt))
                if len(self._per_dt) >= PER_DT_CACHE:
                    self._per_dt.clear()
                self._per_dt[dt] = k
            self._k = k
            self._dt = dt
        return self._k

    def state(self) -> TranslationState:
        """The state :func:`translation_step` takes."""
        p, v, d, b = self.p, self.v, self.d, self.b
        return TranslationState(p is not None, (0.0, 0.0, 0.0) if p is None else (p[0], p[1], p[2]),
                                (v[0], v[1], v[2]), (d[0], d[1], d[2]), (b[0], b[1], b[2]))

    def set_state(self, st: TranslationState) -> None:
        self.p = list(st.p) if st.started else None
        self.v, self.d, self.b = list(st.v), list(st.d), list(st.b)

    def update(self, pos: Vec3, vel: Vec3, acc: Vec3, dt: float) -> tuple[Vec3, Vec3]:
        """One measurement; ``acc`` is the known acceleration held since the last one."""
        st = self.state()
        gains = self._gains(dt) if st.started and dt > 0.0 else self._k
        st, p, v = translation_step(gains, self.bias_gain, self.dist_max, st, pos, vel, acc, dt)
        self.set_state(st)
        return p, v
