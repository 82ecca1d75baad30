"""The plant-side conditions of :class:`smc_offboard.conditions.World` for a batch group's
samples on arrays: the battery's scale on the rotors' input, and the terms added to (17)-(22)
(rotor drag in the wind, the airframe's drag made air-relative, thrust off the centre of
gravity), as ``World.begin_step`` computes them once per plant step.

Each sample's gusts are its scalar :class:`~smc_offboard.conditions.wind.DrydenGusts`, started
on its own ``stream(seed, "wind")`` (the stationary start drawn there); its steps draw nothing
but ``standard_normal(3)``, which a Generator gives in blocks of B rows of 3 as B successive
calls, so they are pre-drawn. The arithmetic is the scalar one's, its constant factors taken
from the scalar objects (the same products in the same order).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from smc_offboard.batch.arrays import Arr
from smc_offboard.batch.setup import SimSetup
from smc_offboard.conditions import World
from smc_offboard.core.params import VehicleParams
from smc_offboard.model.dynamics import PlantInput, axis_drag, rotation

_rotation: Any = rotation
_axis_drag: Any = axis_drag
_PlantInput: Any = PlantInput

#: Gust steps drawn per sample at a time.
BLOCK = 256


def _col(vals: Sequence[Any]) -> Arr:
    return np.array(vals, dtype=float)


def _where(mask: Arr, a: Arr, b: Any) -> Arr:
    """``np.where(mask, a, b)``; ``a`` itself where every sample is in ``mask``."""
    return a if mask.all() else np.where(mask, a, b)


class WorldArrays:
    """Every sample's :class:`~smc_offboard.conditions.World`; :meth:`begin_step` per plant
    step gives the input and the extra terms (None where a sample has none)."""

    def __init__(self, setups: Sequence[SimSetup], plants: Sequence[VehicleParams],
                 h: float) -> None:
        self.args = [(s.conditions if s.seed is None
                      else dataclasses.replace(s.conditions, seed=s.seed), p, h)
                     for s, p in zip(setups, plants, strict=True)]
        self.reset()

    @staticmethod
    def of(setups: Sequence[SimSetup], plants: Sequence[VehicleParams],
           h: float) -> WorldArrays | None:
        if not any(World(s.conditions, p, h).active for s, p in zip(setups, plants,
                                                                    strict=True)):
            return None
        return WorldArrays(setups, plants, h)

    def reset(self) -> None:
        worlds = [World(*a) for a in self.args]
        self.active = np.array([w.active for w in worlds])
        self.battery = np.array([w.battery for w in worlds])
        self.scale0 = _col([w.scale0 for w in worlds])
        self.drop = _col([w.drop_per_s for w in worlds])
        self.windy = np.array([w.windy for w in worlds])
        self.k_drag = _col([w.k_drag for w in worlds])
        self.airframe = np.array([w.airframe_drag for w in worlds])
        self.lin = _col([w.lin_drag for w in worlds]).T
        self.quad = _col([w.quad_drag for w in worlds]).T
        self.mass = _col([w.plant.mass_kg for w in worlds])
        self.cog = np.array([bool(w.cog[0] or w.cog[1]) for w in worlds])
        self.rx, self.ry = _col([w.cog[0] for w in worlds]), _col([w.cog[1] for w in worlds])
        self.inv_ix = _col([w.inv_i[0] for w in worlds])
        self.inv_iy = _col([w.inv_i[1] for w in worlds])
        self.extra = self.windy | self.cog
        winds = [w.wind for w in worlds]
        self.mean = _col([w.mean for w in winds]).T
        self.along = _col([w._along for w in winds]).T
        gusts = [w.gusts for w in winds]
        self.gusty = np.array([g is not None for g in gusts])
        self.rngs = [g.rng if g is not None else None for g in gusts]
        sqrt3 = math.sqrt(3.0)

        def per(f: Any) -> Arr:
            return _col([f(g) if g is not None else 0.0 for g in gusts])

        self.a_u = per(lambda g: g.a_u)
        self.c_u = per(lambda g: g.s_u * math.sqrt(1.0 - g.a_u**2))
        self.u = per(lambda g: g.u)
        self.tau = [per(lambda g, i=i: g.tau[i]) for i in (1, 2)]
        self.t2 = [t * t for t in self.tau]
        self.two_tau = [2.0 * t for t in self.tau]
        self.noise = [per(lambda g, i=i, s=s: math.sqrt(
            getattr(g, s) * getattr(g, s) * g.tau[i] * g.dt) / (g.tau[i] * g.tau[i]))
            for i, s in ((1, "s_v"), (2, "s_w"))]
        self.lead = [per(lambda g, i=i: sqrt3 * g.tau[i]) for i in (1, 2)]
        self.x = [[per(lambda g, i=i, j=j: g._x[i][j]) for j in (0, 1)] for i in (0, 1)]
        self.dt = per(lambda g: g.dt)
        self.buf = np.empty((len(gusts), BLOCK, 3))
        self.cur = np.full(len(gusts), BLOCK)
        self.gusty_idx = np.flatnonzero(self.gusty)
        self.every_gusty = bool(self.gusty.all())

    def take(self, pos: Arr) -> WorldArrays:
        """These worlds for the samples at ``pos`` only (their state and streams kept)."""
        out = object.__new__(WorldArrays)
        for k, v in vars(self).items():
            if isinstance(v, np.ndarray) and k != "gusty_idx":
                v = v[..., pos] if v.ndim == 2 and k in ("lin", "quad", "mean", "along") else (
                    v[pos])
            elif k in ("tau", "t2", "two_tau", "noise", "lead"):
                v = [a[pos] for a in v]
            elif k == "x":
                v = [[a[pos] for a in row] for row in v]
            elif k in ("rngs", "args"):
                v = [v[i] for i in pos]
            setattr(out, k, v)
        out.gusty_idx = np.flatnonzero(out.gusty)
        out.every_gusty = bool(out.gusty.all())
        return out

    def _normals(self) -> Arr:
        """The next standard_normal(3) of each gusty sample: (3, gusty)."""
        j, cur, buf = self.gusty_idx, self.cur, self.buf
        for i in j[cur[j] >= BLOCK].tolist():
            buf[i] = self.rngs[i].standard_normal((BLOCK, 3))
            cur[i] = 0
        out = buf.reshape(-1, 3)[j * BLOCK + cur[j]]  # buf[j, cur[j]], one index
        cur[j] += 1
        return out.T

    def _wind(self) -> tuple[Arr, Arr, Arr]:
        """Wind.step of every sample (DrydenGusts.step where it gusts)."""
        m = self.mean
        if not len(self.gusty_idx):
            return m[0], m[1], m[2]
        j: Arr | slice = slice(None) if self.every_gusty else self.gusty_idx  # views if all
        n = self._normals()
        self.u[j] = self.a_u[j] * self.u[j] + self.c_u[j] * n[0]
        out = [self.u[j]]
        dt = self.dt[j]
        for i in range(2):
            x1, x2 = self.x[i][0][j], self.x[i][1][j]
            x1n = x1 + dt * x2
            x2n = x2 + dt * (-x1 - self.two_tau[i][j] * x2) / self.t2[i][j] + (
                self.noise[i][j] * n[i + 1])
            self.x[i][0][j], self.x[i][1][j] = x1n, x2n
            out.append(x1n + self.lead[i][j] * x2n)
        u, v, w = out
        ax, ay = self.along[0][j], self.along[1][j]
        gusts = (m[0][j] + u * ax - v * ay, m[1][j] + u * ay + v * ax, m[2][j] + w)
        if self.every_gusty:
            return gusts
        e = (m[0].copy(), m[1].copy(), m[2].copy())
        for a, g in zip(e, gusts, strict=True):
            a[j] = g
        return e

    def begin_step(self, t: float, x: list[Arr], u: Any, sin: Any = np.sin,
                   cos: Any = np.cos) -> tuple[Any, list[Any] | None]:
        """World.begin_step of every sample: (the input, the 12 extra terms (0.0 where no
        sample has one) or None); ``sin``, ``cos``: numpy's, or those of the row's angles
        computed once (``Trig``)."""
        if self.battery.any():
            k = np.maximum(0.05, self.scale0 - self.drop * t)
            b = self.battery
            if b.all():
                u = _PlantInput(*(a * k for a in u[:4]), u[4] * np.sqrt(k))
            else:
                k = np.where(b, k, 1.0)
                sk = np.sqrt(k)
                u = _PlantInput(*(np.where(b, a * k, a) for a in u[:4]),
                                np.where(b, u[4] * sk, u[4]))
        if not self.extra.any():
            return u, None
        extra: list[Any] = [0.0] * 12  # 0.0 where no term: the same sums as with zeros
        if self.windy.any():
            w = self._wind()
            r = _rotation(x[9], x[10], x[11], sin, cos)
            wb = [r[0][j] * w[0] + r[1][j] * w[1] + r[2][j] * w[2] for j in range(3)]
            for i in (3, 4):
                extra[i] = _where(self.windy, -self.k_drag * (x[i] - wb[i - 3]), 0.0)
            if self.airframe.any():
                both = self.windy & self.airframe
                for i in (3, 4, 5):
                    lin, quad = self.lin[i - 3], self.quad[i - 3]
                    air = (_axis_drag(lin, quad, x[i] - wb[i - 3]) - _axis_drag(lin, quad, x[i])
                           ) / self.mass
                    extra[i] = _where(both, extra[i] + air, extra[i])
        if self.cog.any():
            extra[6] = _where(self.cog, -self.ry * u[0] * self.inv_ix, 0.0)
            extra[7] = _where(self.cog, self.rx * u[0] * self.inv_iy, 0.0)
        return u, extra
