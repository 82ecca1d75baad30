"""The log-space box: round trips, bounds, tied gains, the loader's validation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from smc_offboard.core import params
from smc_offboard.core.params_check import ParamError
from smc_offboard.tune.space import KNOBS, SPAN, Space


@pytest.fixture(scope="module")
def hand() -> params.SOSMCHWGains:
    return params.load_gains("sosmc_hw")


def test_hand_gains_are_the_origin_and_round_trip(hand: params.SOSMCHWGains) -> None:
    sp = Space(hand)
    v = sp.values(hand)
    assert v[sp.names.index("c.z")] == hand.c.z
    assert np.allclose(sp.to_unit(v), 0.0)
    rng = np.random.default_rng(3)
    u = rng.uniform(sp.lower_u, sp.upper_u)
    assert np.allclose(sp.to_unit(sp.from_unit(u)), u, rtol=0, atol=1e-12)
    g = sp.gains_at(u)
    assert np.allclose(sp.to_unit(sp.values(g)), u, rtol=0, atol=1e-12)


def test_bounds_are_a_factor_of_span_within_the_schema(hand: params.SOSMCHWGains) -> None:
    sp = Space(hand)
    v = sp.values(hand)
    lo, hi = sp.from_unit(sp.lower_u), sp.from_unit(sp.upper_u)
    assert np.allclose(lo, v / SPAN)
    i = sp.names.index("delay_margin")
    assert hi[i] == pytest.approx(1.0)  # 0.3 x 5 would leave the schema's (0, 1]
    k = sp.names.index("obs_dist_max_m_s2")
    assert hi[k] == pytest.approx(20.0)  # 5 x 5 would leave the schema's [0, 20]
    j = sp.names.index("c.z")
    assert hi[j] == pytest.approx(v[j] * SPAN)
    assert np.allclose(sp.from_unit(np.full(len(KNOBS), 9.0)), hi)  # clipped


def test_tied_gains_and_untouched_keys(hand: params.SOSMCHWGains) -> None:
    sp = Space(hand)
    v = sp.values(hand)
    v[sp.names.index("c.phi_theta")] = 7.0
    v[sp.names.index("obs_vel_bw_rad_s.xy")] = 13.0
    g = sp.gains(v)
    assert g.c.phi == g.c.theta == 7.0
    assert g.obs_vel_bw_rad_s[:2] == (13.0, 13.0)
    assert g.obs_vel_bw_rad_s[2] == hand.obs_vel_bw_rad_s[2]
    assert (g.c.psi, g.lipschitz.psi, g.thrust_max_frac) == (
        hand.c.psi, hand.lipschitz.psi, hand.thrust_max_frac)


def test_gains_go_through_the_loaders_validation(hand: params.SOSMCHWGains) -> None:
    sp = Space(hand)
    v = sp.values(hand)
    v[sp.names.index("delay_margin")] = 2.0  # beyond the schema's bound (not clipped here)
    with pytest.raises(ParamError, match="delay_margin"):
        sp.gains(v)
    with pytest.raises(ParamError, match="obs_vel_bias_bw_rad_s"):
        Space(dataclasses.replace(hand, obs_vel_bias_bw_rad_s=0.0))
