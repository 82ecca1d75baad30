"""Metrics on synthetic histories whose values are known in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smc_offboard.analysis.metrics import compute_metrics, settle_time
from smc_offboard.core.history import COLUMNS

KEYS = {"scenario", "controller", "duration_s", "rmse", "iae", "settle_s", "chattering",
        "thrust_n", "saturated_fraction", "wall_s"}


def history(t: np.ndarray, **cols: np.ndarray) -> dict[str, np.ndarray]:
    h = {c: np.zeros_like(t) for c in COLUMNS}
    h["t_s"] = t
    h.update(cols)
    return h


def test_rmse_and_iae_of_known_signals():
    """GIVEN over T = 5 periods: e_x = A sin(w t), e_y = c, e_z = k t (uniform 1 ms samples)
    THEN RMSE_x = A / sqrt 2, IAE_x = 2 A T / pi; RMSE_y = |c|, IAE_y = |c| T;
    RMSE_z = k T / sqrt 3, IAE_z = k T^2 / 2."""
    A, w, c, k = 0.3, 2 * math.pi * 0.5, -0.07, 0.02
    T = 5 * (2 * math.pi / w)
    t = np.linspace(0.0, T, 10001)
    ref = 1.0 + 0.2 * t  # a moving reference: only output - reference matters
    h = history(t, x=ref + A * np.sin(w * t), x_ref=ref, y=np.full_like(t, 2.0 + c),
                y_ref=np.full_like(t, 2.0), z=3.0 + k * t, z_ref=np.full_like(t, 3.0))
    m = compute_metrics(h, "s-test", "sosmc", wall_s=1.5)
    assert set(m) == KEYS
    assert (m["scenario"], m["controller"], m["wall_s"]) == ("s-test", "sosmc", 1.5)
    assert m["duration_s"] == pytest.approx(T)
    assert m["rmse"]["x"] == pytest.approx(A / math.sqrt(2), rel=1e-9)
    assert m["iae"]["x"] == pytest.approx(2 * A * T / math.pi, rel=1e-5)
    assert m["rmse"]["y"] == pytest.approx(abs(c), rel=1e-12)
    assert m["iae"]["y"] == pytest.approx(abs(c) * T, rel=1e-12)
    assert m["rmse"]["z"] == pytest.approx(k * T / math.sqrt(3), rel=1e-6)
    assert m["iae"]["z"] == pytest.approx(k * T * T / 2, rel=1e-12)
    assert m["rmse"]["psi"] == 0.0 and m["iae"]["psi"] == 0.0


def test_yaw_error_is_wrapped():
    """GIVEN psi_ref = pi - 0.01 and psi = -pi + 0.01 (0.02 rad apart across the cut)
    THEN the yaw error is 0.02 rad, not 2 pi - 0.02."""
    t = np.linspace(0.0, 2.0, 201)
    h = history(t, psi=np.full_like(t, -math.pi + 0.01), psi_ref=np.full_like(t, math.pi - 0.01))
    m = compute_metrics(h, "s", "c")
    assert m["rmse"]["psi"] == pytest.approx(0.02, rel=1e-9)
    assert m["iae"]["psi"] == pytest.approx(0.04, rel=1e-9)


def test_integrals_are_weighted_by_time_for_uneven_samples():
    """GIVEN unevenly spaced samples of e = t on [0, 2] THEN IAE = 2 (trapezoid exact on a line)
    and RMSE of a constant is the constant, whatever the spacing."""
    t = np.array([0.0, 0.001, 0.002, 0.003, 0.5, 1.7, 2.0])
    m = compute_metrics(history(t, x=t.copy(), y=np.full_like(t, 0.4)), "s", "c")
    assert m["iae"]["x"] == pytest.approx(2.0, rel=1e-12)
    assert m["rmse"]["y"] == pytest.approx(0.4, rel=1e-12)


def test_settle_time_of_exponential_decay():
    """GIVEN e = e0 exp(-t / tau) (either sign) THEN the settle time (|e| < 1 cm for good) is
    the first sample after tau ln(e0 / 0.01)."""
    h_s, tau = 1e-3, 0.3
    t = np.arange(0.0, 5.0 + h_s / 2, h_s)
    t_star = tau * math.log(0.5 / 0.01)
    for sign in (1.0, -1.0):
        m = compute_metrics(history(t, z=sign * 0.5 * np.exp(-t / tau)), "s", "c")
        assert t_star < m["settle_s"]["z"] <= t_star + h_s + 1e-12
    assert m["settle_s"]["x"] == 0.0  # always inside


def test_settle_time_of_a_step_a_late_spike_and_never():
    t = np.round(np.arange(0.0, 10.0 + 5e-4, 1e-3), 9)
    step = np.where(t < 2.0, 1.0, 0.0)
    assert settle_time(t, step, 0.01) == pytest.approx(2.0)
    spike = np.where(np.isclose(t, 5.0), 0.02, 0.0)  # one sample out at t = 5 s
    assert settle_time(t, spike, 0.01) == pytest.approx(5.001)
    assert settle_time(t, np.full_like(t, 0.02), 0.01) is None
    assert settle_time(t, np.where(t < 9.999, 0.0, 1.0), 0.01) is None  # last sample out
    m = compute_metrics(history(t, psi=np.full_like(t, 0.05)), "s", "c")
    assert m["settle_s"]["psi"] is None


def test_chattering_of_a_two_sample_limit_cycle_and_a_sine():
    """GIVEN thrust = 13 + A (-1)^k flipping every Ts (the sgn limit cycle) THEN chattering =
    total variation / duration = 2 A / Ts; GIVEN tau_x = a sin(w t) over whole periods THEN it is
    4 a per period, i.e. 2 a w / pi; a constant command gives 0."""
    Ts, A, a, w = 1e-3, 3.0, 0.2, 2 * math.pi
    n = 4000
    t = Ts * np.arange(n + 1)
    flip = 13.0 + A * (-1.0) ** np.arange(n + 1)
    m = compute_metrics(history(t, thrust_n=flip, tau_x_nm=a * np.sin(w * t),
                                tau_z_nm=np.full_like(t, 0.1)), "s", "c")
    assert m["chattering"]["thrust"] == pytest.approx(2 * A / Ts, rel=1e-12)
    assert m["chattering"]["tau_x"] == pytest.approx(2 * a * w / math.pi, rel=1e-5)
    assert m["chattering"]["tau_z"] == 0.0
    assert m["thrust_n"] == {"min": 13.0 - A, "max": 13.0 + A}


def test_saturated_fraction_is_the_share_of_saturated_samples():
    t = np.linspace(0.0, 1.0, 1000)
    sat = np.zeros_like(t)
    sat[:300] = 1.0
    assert compute_metrics(history(t, saturated=sat), "s", "c")["saturated_fraction"] == 0.3
    h = history(t)
    del h["saturated"]
    assert compute_metrics(h, "s", "c")["saturated_fraction"] is None


def test_a_single_sample_is_rejected():
    with pytest.raises(ValueError):
        compute_metrics(history(np.array([0.0])), "s", "c")
