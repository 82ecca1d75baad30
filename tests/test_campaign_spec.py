"""Campaign specs: one-line errors naming the file and the key, and samples fully determined
by (seed, index)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from smc_offboard.batch import run_batch
from smc_offboard.campaign.spec import CAMPAIGNS_DIR, conditions_seed, draw, load_plan, setups
from smc_offboard.cli.sim import main
from smc_offboard.control import CONTROLLERS
from smc_offboard.core.params import load_vehicle
from smc_offboard.core.params_check import ParamError

BASE = {"name": "t", "scenarios": ["s2", "s3"], "controllers": ["sosmc"], "samples": 4,
        "seed": 7, "duration_s": 0.2, "chunk_size": 2}


def _spec(tmp_path: Path, **changes) -> Path:
    d = {**BASE, **changes}
    p = tmp_path / "spec.yaml"
    p.write_text(yaml.safe_dump(d, allow_unicode=True))
    return p


@pytest.mark.parametrize(("changes", "key", "words"), [
    ({"colour": "red"}, "colour", "unknown key"),
    ({"samples": 0}, "samples", "must be >= 1"),
    ({"controllers": ["sosmc", "lqr"]}, "controllers[1]", "unknown controller 'lqr'"),
    ({"scenarios": ["s9"]}, "scenarios", "unknown scenario 's9'"),
    ({"conditions": ["stormy"]}, "conditions", "unknown conditions 'stormy'"),
    ({"parameters": {"plant.mass_kg": {"uniform": [2.0, 1.0]}}},
     "parameters.plant.mass_kg.uniform", "low 2 > high 1"),
    ({"parameters": {"plant.mass_kg": {"normal": [1.3, -0.1]}}},
     "parameters.plant.mass_kg.normal", "sigma must be >= 0"),
    ({"parameters": {"plant.mass_kg": {"log_uniform": [0.0, 2.0]}}},
     "parameters.plant.mass_kg.log_uniform", "low must be > 0"),
    ({"parameters": {"plant.mass_kg": {"gamma": [1, 2]}}}, "parameters.plant.mass_kg",
     "expected one of uniform, normal, log_uniform, choice"),
    ({"parameters": {"plant.mass_kg": {"uniform": "±120 %"}}},
     "parameters.plant.mass_kg.uniform", "must be in (0, 100) %"),
    ({"parameters": {"plant.mass": {"uniform": "±20 %"}}}, "parameters.plant.mass",
     "mass does not exist"),
    ({"parameters": {"wheels.count": {"choice": [3, 4]}}}, "parameters.wheels.count",
     "unknown target 'wheels'"),
    ({"parameters": {"scenario.trajectory.radius_m": {"uniform": [0.5, 1.0]}}},
     "parameters.scenario.trajectory.radius_m", "radius_m does not exist"),
    ({"parameters": {"scenario.disturbances[3].amplitude": {"uniform": [0.5, 1.0]}}},
     "parameters.scenario.disturbances[3].amplitude", "does not exist"),
    ({"parameters": {"conditions.link.loss_fraction": {"uniform": [0.0, 0.9]}}},
     "parameters.conditions.link.loss_fraction", "must be <= 0.5"),
    ({"parameters": {"gains.fosmc.beta.z": {"uniform": "±20 %"}}},
     "parameters.gains.fosmc.beta.z", "with a controller of the spec"),
    ({"parameters": {"control_rate_hz": {"uniform": [50, 2000]}}},
     "parameters.control_rate_hz", "must be in (0, 1000]"),
    ({"control_rate_hz": 300.0}, "control_rate_hz", "must divide the plant rate"),
    ({"parameters": {"conditions.link.telemetry_latency_s": {"uniform": "×3-×0.5"}}},
     "parameters.conditions.link.telemetry_latency_s.uniform", "×3 > ×0.5"),
    ({"parameters": {"conditions.link.telemetry_latency_s": {"log_uniform": "x0-x3"}}},
     "parameters.conditions.link.telemetry_latency_s.log_uniform",
     "a log-uniform factor must be > 0"),
    ({"parameters": {"conditions.link.telemetry_latency_s": {"normal": "×0.5-×3"}}},
     "parameters.conditions.link.telemetry_latency_s.normal", "'×LOW-×HIGH' for uniform or"),
    ({"parameters": {"conditions.wind.mean_enu_m_s.from_deg": {"uniform": "±20 %"}}},
     "parameters.conditions.wind.mean_enu_m_s.from_deg", "takes an absolute distribution"),
    ({"parameters": {"conditions.wind.mean_enu_m_s.speed": {"uniform": [-1.0, 5.0]}}},
     "parameters.conditions.wind.mean_enu_m_s.speed", "-1 for conditions.wind.mean_enu_m_s"
     ".speed: must be >= 0"),
    ({"parameters": {"conditions.wind.mean_enu_m_s.speed": {"uniform": [0.0, 80.0]}}},
     "parameters.conditions.wind.mean_enu_m_s.speed", "wind.mean_enu_m_s = [80, "),
    ({"parameters": {"conditions.link.loss_fraction.speed": {"uniform": [0.0, 0.1]}}},
     "parameters.conditions.link.loss_fraction.speed", "has no field 'speed'"),
])
def test_a_bad_spec_is_one_line_naming_the_file_and_the_key(tmp_path, capsys, changes, key,
                                                            words):
    spec = _spec(tmp_path, **changes)
    out = tmp_path / "out"
    rc = main(["campaign", str(spec), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert len(err.splitlines()) == 1, err
    assert f"{spec}: {key}" in err and words in err, err
    assert not out.exists()  # nothing written


def test_every_controller_and_every_kind_of_target_is_accepted(tmp_path):
    spec = _spec(tmp_path, controllers=list(CONTROLLERS), conditions=["ideal", "windy"],
                 parameters={
                     "plant.mass_kg": {"uniform": "±20 %"},
                     "plant.motor_time_constant_s": {"uniform": [0.0, 0.03]},
                     "vehicle.arm_length_m": {"normal": "±5 %"},
                     "scenario.initial.pos_offset_enu_m[2]": {"uniform": [-0.2, 0.2]},
                     "scenario.disturbances[*].omega_rad_s": {"choice": [1.0, 3.0]},
                     "conditions.wind.mean_enu_m_s[0]": {"uniform": [-3, 3]},
                     "conditions.estimate.pos_sigma_m[*]": {"log_uniform": [1e-4, 1e-2]},
                     "conditions.link.telemetry_latency_s": {"uniform": [0.0, 0.02]},
                     "conditions.link.loss_fraction": {"uniform": [0.0, 0.1]},
                     "gains.sosmc.beta.z": {"uniform": "±20 %"},
                     "position_loop.kp_xy_1_s2": {"uniform": [3.0, 5.0]},
                     "control_rate_hz": {"choice": [100, 250, 500]}})
    plan = load_plan(spec)
    flights = setups(plan, 1)  # index 1: s3, the sine d4
    assert len(flights) == len(CONTROLLERS) * 2
    f = next(f for f in flights if f.controller == "sosmc" and f.condition == "windy")
    v, s = f.values, f.setup
    nominal = load_vehicle()
    assert s.scenario.plant["mass_kg"] == pytest.approx(nominal.mass_kg * v["plant.mass_kg"])
    assert s.vehicle.mass_kg == nominal.mass_kg  # the controller keeps its model
    assert s.vehicle.arm_length_m == pytest.approx(nominal.arm_length_m
                                                   * v["vehicle.arm_length_m"])
    assert s.scenario.disturbances[0].omega_rad_s == v["scenario.disturbances[*].omega_rad_s"]
    assert s.scenario.initial.pos_offset_enu_m[2] == v["scenario.initial.pos_offset_enu_m[2]"]
    assert s.conditions.wind.mean_enu_m_s[0] == v["conditions.wind.mean_enu_m_s[0]"]
    assert s.conditions.wind.rotor_drag_1_s > 0  # the rest of windy.yaml is kept
    assert set(s.conditions.estimate.pos_sigma_m) == {v["conditions.estimate.pos_sigma_m[*]"]}
    assert s.position_loop.kp_xy_1_s2 == v["position_loop.kp_xy_1_s2"]
    assert s.decimation == round(1000 / v["control_rate_hz"])
    assert v["control_rate_hz"] in (100, 250, 500)
    assert s.seed == conditions_seed(plan, 1)
    other = next(f for f in flights if f.controller == "fosmc").setup
    assert other.gains.beta.z == pytest.approx(load_plan(spec).gains[1][1].beta.z)
    sosmc_gains = dict(plan.gains)["sosmc"]
    assert s.gains.beta.z == pytest.approx(sosmc_gains.beta.z * v["gains.sosmc.beta.z"])


def test_a_wildcard_over_an_empty_list_sets_nothing_for_that_scenario(tmp_path):
    spec = _spec(tmp_path, scenarios=["s1", "s3"],
                 parameters={"scenario.disturbances[*].amplitude": {"uniform": "±50 %"}})
    plan = load_plan(spec)
    assert math.isnan(setups(plan, 0)[0].values["scenario.disturbances[*].amplitude"])  # s1
    f = setups(plan, 1)[0]
    assert f.setup.scenario.disturbances[0].amplitude == pytest.approx(
        2.5 * f.values["scenario.disturbances[*].amplitude"])
    only_s1 = _spec(tmp_path, scenarios=["s1"],
                    parameters={"scenario.disturbances[*].amplitude": {"uniform": "±50 %"}})
    with pytest.raises(ParamError, match="sets nothing"):
        load_plan(only_s1)


def test_distributions_have_their_support_and_snapped_rates_divide_the_plant_rate(tmp_path):
    spec = _spec(tmp_path, samples=400, parameters={
        "plant.mass_kg": {"uniform": "±20 %"},
        "plant.ixx_kg_m2": {"normal": [0.0128, 0.02]},  # truncated to > 0 by redrawing
        "conditions.link.loss_fraction": {"log_uniform": [0.001, 0.1]},
        "control_rate_hz": {"log_uniform": [50, 1000]}})
    plan = load_plan(spec)
    d = [draw(plan, i) for i in range(400)]
    mass = np.array([x["plant.mass_kg"] for x in d])
    assert mass.min() >= 0.8 and mass.max() <= 1.2 and 0.95 < mass.mean() < 1.05
    ixx = np.array([x["plant.ixx_kg_m2"] for x in d])
    assert ixx.min() > 0 and ixx.max() <= 10.0
    loss = np.log10([x["conditions.link.loss_fraction"] for x in d])
    assert loss.min() >= -3 and loss.max() <= -1 and abs(np.median(loss) + 2) < 0.25
    rates = {x["control_rate_hz"] for x in d}
    assert all(abs(1000 / r - round(1000 / r)) < 1e-9 and 50 <= r <= 1000 for r in rates)
    assert len(rates) > 10


def test_a_sample_is_determined_by_seed_and_index_alone(tmp_path):
    params = {"plant.mass_kg": {"uniform": "±20 %"},
              "conditions.estimate.pos_sigma_m[0]": {"uniform": [0.0, 0.01]}}
    small = load_plan(_spec(tmp_path, samples=10, conditions=["px4-ekf"], parameters=params))
    large = load_plan(_spec(tmp_path, samples=1000, chunk_size=7, conditions=["px4-ekf"],
                            parameters={**params, "plant.izz_kg_m2": {"uniform": "±20 %"}}))
    for i in (0, 3, 9):
        a, b = draw(small, i), draw(large, i)
        assert a == {k: b[k] for k in a}  # another parameter does not shift this one's stream
        assert conditions_seed(small, i) == conditions_seed(large, i)
    assert draw(small, 3) != draw(small, 4)
    reseeded = load_plan(_spec(tmp_path, seed=8, conditions=["px4-ekf"], parameters=params))
    assert draw(reseeded, 3) != draw(small, 3)
    # built again, a sample flies to the same outcome bit for bit (noise seeded per sample)
    assert run_batch([setups(small, 3)[0].setup]) == run_batch([setups(small, 3)[0].setup])
    other = run_batch([setups(small, 4)[0].setup])
    assert other != run_batch([setups(small, 3)[0].setup])


def test_the_shipped_campaigns_load():
    for p in sorted(CAMPAIGNS_DIR.glob("*.yaml")):
        plan = load_plan(p)
        assert plan.spec.samples >= 1 and plan.parameters
    paper = load_plan(CAMPAIGNS_DIR / "paper.yaml")
    assert paper.spec.samples == 10_000
    assert [s.name for s in paper.scenarios] == ["s1", "s2", "s3"]
    assert set(paper.spec.controllers) == {"sosmc", "fosmc", "sosmc_hga"}
    names = {p.name for p in paper.parameters}
    assert {"plant.mass_kg", "plant.ixx_kg_m2", "scenario.disturbances[*].amplitude",
            "control_rate_hz"} <= names


def _bearing(x: float, y: float) -> float:
    """The compass bearing an ENU horizontal vector comes from (0 north, 90 east)."""
    return math.degrees(math.atan2(-x, -y)) % 360.0


@pytest.mark.parametrize("order", ["speed first", "bearing first"])
def test_a_polar_wind_sets_speed_and_bearing_and_keeps_the_rest(tmp_path, order):
    polar = {"conditions.wind.mean_enu_m_s.speed": {"uniform": [0.0, 10.0]},
             "conditions.wind.mean_enu_m_s.from_deg": {"uniform": [0.0, 360.0]}}
    if order == "bearing first":  # over ideal's zero wind: the bearing must not be lost
        polar = dict(reversed(polar.items()))
    plan = load_plan(_spec(tmp_path, samples=50, conditions=["ideal", "windy"],
                           parameters=polar))
    windy = load_plan(_spec(tmp_path, conditions=["windy"])).conditions[0]
    for i in range(50):
        for f in setups(plan, i):
            v, w = f.values, f.setup.conditions.wind
            speed, frm = (v[f"conditions.wind.mean_enu_m_s.{k}"] for k in ("speed", "from_deg"))
            assert 0.0 <= speed <= 10.0 and 0.0 <= frm <= 360.0
            x, y, z = w.mean_enu_m_s
            assert math.hypot(x, y) == pytest.approx(speed, abs=1e-12)
            assert _bearing(x, y) == pytest.approx(frm % 360.0, abs=1e-6)
            assert z == 0.0
            if f.condition == "windy":
                assert w.turbulence == windy.wind.turbulence
    # named as a wind is: from the west blows towards +x (east), from the north towards -y
    west = load_plan(_spec(tmp_path, parameters={
        "conditions.wind.mean_enu_m_s.speed": {"choice": [4.0]},
        "conditions.wind.mean_enu_m_s.from_deg": {"choice": [270.0]}}))
    assert setups(west, 0)[0].setup.conditions.wind.mean_enu_m_s == pytest.approx(
        (4.0, 0.0, 0.0), abs=1e-12)
    north = load_plan(_spec(tmp_path, conditions=["windy"], parameters={
        "conditions.wind.mean_enu_m_s.from_deg": {"choice": [0.0]}}))  # windy's 5 m/s kept
    assert setups(north, 0)[0].setup.conditions.wind.mean_enu_m_s == pytest.approx(
        (0.0, -5.0, 0.0), abs=1e-12)


def test_a_factor_range_is_a_factor_of_each_targets_nominal_value(tmp_path):
    plan = load_plan(_spec(tmp_path, samples=300, conditions=["px4-ekf"], parameters={
        "conditions.link.telemetry_latency_s": {"log_uniform": "×0.5-×3"},
        "conditions.link.setpoint_latency_s": {"uniform": "x0.5..x3"}}))
    nominal = plan.conditions[0].link
    tel, sp = [], []
    for i in range(300):
        f = setups(plan, i)[0]
        a = f.values["conditions.link.telemetry_latency_s"]
        b = f.values["conditions.link.setpoint_latency_s"]
        link = f.setup.conditions.link
        assert link.telemetry_latency_s == pytest.approx(nominal.telemetry_latency_s * a)
        assert link.setpoint_latency_s == pytest.approx(nominal.setpoint_latency_s * b)
        assert link.telemetry_jitter_s == nominal.telemetry_jitter_s
        tel.append(a)
        sp.append(b)
    assert 0.5 <= min(tel) and max(tel) <= 3.0 and 0.5 <= min(sp) and max(sp) <= 3.0
    # log-uniform: median at the geometric mean sqrt(1.5); uniform: at the mean 1.75
    assert abs(np.median(tel) - math.sqrt(1.5)) < 0.12 and abs(np.median(sp) - 1.75) < 0.2


def test_the_field_campaign_is_paired_on_per_sample_draws_and_seeds():
    plan = load_plan(CAMPAIGNS_DIR / "field.yaml")
    spec = plan.spec
    assert spec.samples == 10_000 and spec.controllers == ("sosmc_hw", "px4_cascade")
    assert [s.name for s in plan.scenarios] == ["s1", "s2", "s3"]
    assert [c.name for c in plan.conditions] == ["field"]
    field = plan.conditions[0]
    kt = 0.514444  # m/s
    seeds = set()
    for i in range(60):
        a, b = setups(plan, i)
        assert (a.controller, b.controller) == spec.controllers and a.values == b.values
        assert a.setup.seed == b.setup.seed == conditions_seed(plan, i)  # paired noise
        assert a.setup.conditions == b.setup.conditions and a.setup.scenario == b.setup.scenario
        seeds.add(a.setup.seed)
        v, c = a.values, a.setup.conditions
        for k in ("mass_kg", "ixx_kg_m2", "iyy_kg_m2", "izz_kg_m2"):
            assert 0.8 <= v[f"plant.{k}"] <= 1.2
        assert math.hypot(*c.wind.mean_enu_m_s[:2]) <= 10.0 + 1e-12
        assert 15 * kt - 1e-3 <= c.wind.turbulence.w20_m_s <= 45 * kt + 1e-3
        assert c.wind.turbulence.model == "dryden"
        for k in ("telemetry_latency_s", "setpoint_latency_s"):
            factor = getattr(c.link, k) / getattr(field.link, k)
            assert 0.5 - 1e-12 <= factor <= 3.0 + 1e-12
        assert 1000 / a.setup.decimation in (50, 100, 125, 200, 250, 500)
        assert c.mismatch == field.mismatch and c.battery == field.battery  # field's own
    assert len(seeds) == 60  # the condition's noise seeded per sample
    assert draw(load_plan(CAMPAIGNS_DIR / "field.yaml"), 17) == draw(plan, 17)
