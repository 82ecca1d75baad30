"""The per-dt caches of the law's step (command filters, ``HardwareSOSMC._retune``, the
translational observer's gains): a dt met again gives what a fresh computation gives, bit for
bit, and the filters' coefficients agree with an exponential computed here by its own series."""

from __future__ import annotations

import math
import random

import pytest

from smc_offboard.control import filters, make_controller
from smc_offboard.control.filters import CommandFilter
from smc_offboard.control.sosmc_hw import HardwareSOSMC
from smc_offboard.core import params
from smc_offboard.core.types import Reference, VehicleState

OMEGA, ZETA = 25.0, 0.9


def irregular_dts(n: int, seed: int = 7) -> list[float]:
    """dt of millisecond timestamps (2-8 ms steps) at a few magnitudes of t, values repeating."""
    rng = random.Random(seed)
    t_ms, out = 1000, []
    for _ in range(n):
        step = rng.choice((4, 4, 4, 3, 2, 8, 5))
        out.append((t_ms + step) / 1000.0 - t_ms / 1000.0)
        t_ms += step * (1 if rng.random() < 0.9 else 997)
    return out


def series_coefficients(w: float, z: float, dt: float) -> tuple[float, ...]:
    """(a00, a01, a10, a11, b0, b1): exp([[A, B], [0, 0]] dt) by its plain Taylor series
    (no scaling and squaring; |A dt| < 1 here, 40 terms)."""
    m = [[0.0, dt, 0.0], [-w * w * dt, -2.0 * z * w * dt, w * w * dt], [0.0, 0.0, 0.0]]
    term = [[float(i == j) for j in range(3)] for i in range(3)]
    acc = [row[:] for row in term]
    for k in range(1, 40):
        term = [[math.fsum(term[i][p] * m[p][j] for p in range(3)) / k for j in range(3)]
                for i in range(3)]
        acc = [[acc[i][j] + term[i][j] for j in range(3)] for i in range(3)]
    return acc[0][0], acc[0][1], acc[1][0], acc[1][1], acc[0][2], acc[1][2]


def test_cached_discretisation_equals_a_fresh_one_and_the_series() -> None:
    f = CommandFilter(OMEGA, ZETA)
    dts = irregular_dts(300)
    assert len(set(dts)) < len(dts) / 5  # values met again: the cache is exercised
    for dt in dts:
        ad, bd = f.coefficients(dt)
        got = (*ad[0], *ad[1], *bd)
        fresh_ad, fresh_bd, fresh_step = filters._cached_discretisation.__wrapped__(
            OMEGA, ZETA, dt)
        assert got == (*fresh_ad[0], *fresh_ad[1], *fresh_bd)  # bit for bit (== on floats)
        assert f.step_coefficients(dt) == fresh_step == (*got, OMEGA * OMEGA, 2 * ZETA * OMEGA)
        assert CommandFilter(OMEGA, ZETA).step_coefficients(dt) == fresh_step
        want = series_coefficients(OMEGA, ZETA, dt)
        for g, x in zip(got, want, strict=True):
            assert g == pytest.approx(x, rel=1e-12, abs=1e-15)


def test_filter_over_varying_dt_follows_the_series_exponential() -> None:
    f = CommandFilter(OMEGA, ZETA)
    f.reset(0.0)
    x, v = 0.0, 0.0
    rng = random.Random(3)
    for dt in irregular_dts(400):
        u = rng.uniform(-0.5, 0.5)
        a00, a01, a10, a11, b0, b1 = series_coefficients(OMEGA, ZETA, dt)
        x, v = a00 * x + a01 * v + b0 * u, a10 * x + a11 * v + b1 * u
        nx, nv, acc = f.update(u, dt)
        assert nx == pytest.approx(x, abs=1e-12)
        assert nv == pytest.approx(v, abs=1e-10)
        assert acc == pytest.approx(OMEGA**2 * (u - x) - 2.0 * ZETA * OMEGA * v, abs=1e-8)


def _law() -> HardwareSOSMC:
    law = make_controller("sosmc_hw", params.load_gains("sosmc_hw"), params.load_vehicle(),
                          params.load_position_loop())
    assert isinstance(law, HardwareSOSMC)
    return law


def _forget(law: HardwareSOSMC) -> None:
    """Every per-dt cache emptied: the law computes its constants as without caches."""
    filters._cached_discretisation.cache_clear()
    law._tuned.clear()
    law.observer._per_dt.clear()


def test_varying_dt_law_outputs_equal_the_uncached_law_bit_for_bit() -> None:
    cached, uncached = _law(), _law()
    t = 0.0
    for k, dt in enumerate(irregular_dts(250)):
        t += dt
        c, s = math.cos(0.5 * t), math.sin(0.5 * t)
        ref = Reference((c, s, 2.0), (-0.5 * s, 0.5 * c, 0.0), (-0.25 * c, -0.25 * s, 0.0),
                        0.1 * t, 0.1, 0.0)
        w = 0.01 * math.sin(7.0 * t + 0.3 * k)
        st = VehicleState(t, (c + w, s - w, 2.0 + w), (-0.5 * s + w, 0.5 * c, -w),
                          (0.02 + w, -0.01 - w, 0.1 * t + w), (0.1 * w, -0.2 * w, 0.1 + w))
        a_cmd, a_status = cached.update(t, st, ref, dt)
        _forget(uncached)
        uncached._dt = -1.0
        uncached.observer._dt = -1.0
        uncached.loop.phi_filter._dt = uncached.loop.theta_filter._dt = -1.0
        b_cmd, b_status = uncached.update(t, st, ref, dt)
        assert a_cmd == b_cmd and a_status == b_status
        assert all(map(math.isfinite, (a_cmd.thrust_n, *a_cmd.torque_flu_nm)))


def test_follow_rate_loop_retunes_a_dt_already_met() -> None:
    law = _law()
    dt = 0.004
    law._retune(dt)
    before = law._active
    slopes = (2.0, 3.0, 1.5)
    law.follow_rate_loop(slopes)
    law._retune(dt)
    for surf, old, k in zip(law._active[1:], before[1:], slopes, strict=True):
        assert surf.delta == pytest.approx(max(old.delta, (surf.c / k) ** 2), rel=1e-12)
        assert surf.delta >= (surf.c / k) ** 2 * (1 - 1e-12) > old.delta
