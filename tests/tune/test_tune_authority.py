"""The draws' authority rule against limits computed by hand from the vehicle files: the air
speed at which a_req = k_rotor V + (k_lin V + k_quad V^2) / m reaches g tan(0.5), solved with
the quadratic formula on paper, and the Dryden sigma_u of MIL-F-8785C worked out by hand."""

from __future__ import annotations

import math

import pytest

from smc_offboard.batch import SimSetup
from smc_offboard.campaign.spec import setups
from smc_offboard.conditions import Conditions, load_conditions
from smc_offboard.conditions.schema import (
    MismatchConditions,
    TurbulenceConditions,
    WindConditions,
)
from smc_offboard.core import params
from smc_offboard.tune import draws
from smc_offboard.tune.authority import authority
from smc_offboard.tune.draws import make_draws

# g tan(0.5 rad) = 9.80665 x 0.5463025 = 5.35740 m/s^2 (both files' g; params/position_loop.yaml
# max_tilt_rad 0.5)
# ardupilot-quad: m 3.0 kg, k_lin 0.724 N s/m, k_quad 0.101 N s^2/m^2, rotor drag 0.15 /s:
#   0.033667 V^2 + 0.391333 V - 5.35740 = 0  ->  V* = 8.077 m/s
#   with field's 15 % heavier plant (3.45 kg): 0.029275 V^2 + 0.359855 V - 5.35740 = 0 -> 8.712
# px4-sihsim-quadx: m 1.0 kg, k_lin 1.0: (0.15 + 1.0) V = 5.35740  ->  V* = 4.659 m/s
# Dryden at 2.5 m = 8.202 ft, W20 15.4 m/s: sigma_u = 1.54 / (0.177 + 0.000823 x 8.202)^0.4
#   = 1.54 / 0.18375^0.4 = 1.54 / 0.50780 = 3.033 m/s
LIMITS = {"ardupilot-quad": 8.077, "px4-sihsim-quadx": 4.659}
HEAVY_ARDUPILOT = 8.712
SIGMA_U = 3.033


def _setup(vehicle: str, wind: float, w20: float = 0.0, mass_fraction: float = 0.0) -> SimSetup:
    turb = TurbulenceConditions("dryden" if w20 else "none", w20, 2.5)
    cond = Conditions("t", wind=WindConditions((wind, 0.0, 0.0), turb, 0.15),
                      mismatch=MismatchConditions(mass_fraction=mass_fraction))
    return SimSetup(params.load_scenario("s1"), "sosmc_hw", params.load_gains("sosmc_hw"),
                    params.load_vehicle(vehicle=vehicle), params.load_position_loop(),
                    conditions=cond)


@pytest.mark.parametrize("vehicle", sorted(LIMITS))
def test_steady_wind_limit_is_the_hand_computed_one(vehicle: str) -> None:
    v_star = LIMITS[vehicle]
    assert authority(_setup(vehicle, v_star - 0.02)).within
    assert not authority(_setup(vehicle, v_star + 0.02)).within
    assert authority(_setup(vehicle, 0.0)).available_m_s2 == pytest.approx(5.35740, abs=1e-4)


def test_the_plant_with_the_mismatch_is_what_must_hold() -> None:
    assert authority(_setup("ardupilot-quad", HEAVY_ARDUPILOT - 0.02, mass_fraction=0.15)).within
    assert not authority(_setup("ardupilot-quad", HEAVY_ARDUPILOT + 0.02,
                                mass_fraction=0.15)).within


def test_two_gust_sigmas_are_added_to_the_wind() -> None:
    v = LIMITS["ardupilot-quad"] - 2.0 * SIGMA_U  # 2.011 m/s
    assert authority(_setup("ardupilot-quad", v - 0.02, w20=15.4)).within
    assert not authority(_setup("ardupilot-quad", v + 0.02, w20=15.4)).within


def test_draws_keep_the_first_within_authority_and_count_the_rest() -> None:
    """px4-sihsim-quadx under field: each sample's drawn mass (x 1.15, field's mismatch) and
    wind judged by the hand formula for a linear-drag vehicle."""
    cond = load_conditions("field")
    d = make_draws("px4-sihsim-quadx", cond, "field", ["s1"], 7, 250.0, 1.0, params.PARAMS_DIR,
                   6)
    assert len(d.indices) == 6
    assert d.excluded == d.indices[-1] + 1 - 6
    for i in range(d.indices[-1] + 1):
        s = setups(d.plans[0], i)[0].setup
        m = s.scenario.plant["mass_kg"] * 1.15
        w = s.conditions.wind
        sigma = 0.1 * w.turbulence.w20_m_s / (0.177 + 0.000823 * 2.5 / 0.3048) ** 0.4
        v = math.hypot(w.mean_enu_m_s[0], w.mean_enu_m_s[1]) + 2.0 * sigma
        assert ((0.15 + 1.0 / m) * v <= 9.80665 * math.tan(0.5)) == (i in d.indices)
    assert d.excluded > 0  # field's U(0, 10 m/s) wind is beyond this vehicle on some draws


def test_a_scan_that_finds_too_few_is_one_error(monkeypatch: pytest.MonkeyPatch) -> None:
    # px4-sihsim-quadx, field, seed 1000004: samples 0 and 1 are beyond it (wind 6.1 and
    # 2.6 m/s, W20 21.2 and 21.4 m/s: sigma_u 4.2 m/s)
    monkeypatch.setattr(draws, "SCAN_PER_DRAW", 2)
    with pytest.raises(params.ParamError, match="0 of 2 draws within the vehicle's authority"):
        make_draws("px4-sihsim-quadx", load_conditions("field"), "field", ["s1"], 1_000_004,
                   250.0, 1.0, params.PARAMS_DIR, 1)
