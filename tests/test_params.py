"""The one validated loader: the shipped files load, and every kind of bad file fails with one
ParamError naming the file and the dotted key path."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import pytest
import yaml

from smc_offboard.core import params
from smc_offboard.core.params import (
    PARAMS_DIR,
    FOSMCGains,
    PositionLoopParams,
    Scenario,
    SOSMCGains,
    SOSMCHGAGains,
    VehicleParams,
    load,
    plant_params,
)
from smc_offboard.core.params_check import ParamError


def shipped(rel: str) -> dict:
    return yaml.safe_load((PARAMS_DIR / rel).read_text(encoding="utf-8"))


def write(tmp_path: Path, data, name: str = "bad.yaml") -> Path:
    p = tmp_path / name
    p.write_text(data if isinstance(data, str) else yaml.safe_dump(data), encoding="utf-8")
    return p


def load_error(path: Path, cls: type) -> str:
    with pytest.raises(ParamError) as info:
        load(path, cls)
    msg = str(info.value)
    assert "\n" not in msg  # one line, for the CLI
    assert str(path) in msg
    return msg


# ---------------------------------------------------------------------------------------------
# The shipped files
# ---------------------------------------------------------------------------------------------
def test_shipped_vehicle_is_the_errata_pelican_set():
    v = params.load_vehicle()
    assert (v.mass_kg, v.arm_length_m, v.thrust_coeff_n_s2, v.drag_coeff_nm_s2) == (
        1.32, 0.211, 9.9865e-6, 1.5978e-7)
    assert (v.ixx_kg_m2, v.iyy_kg_m2, v.izz_kg_m2, v.rotor_inertia_kg_m2) == (
        0.0128, 0.0128, 0.0239, 4.3011e-5)
    assert v.omega_max_rad_s == pytest.approx(11.1 / 0.01)  # battery / K_e
    assert v.hover_omega_rad_s == pytest.approx(569, abs=1)  # errata: hover ~ 569 rad/s
    assert v.max_thrust_n == pytest.approx(49, abs=0.5)  # errata: <= ~ 49 N


@pytest.mark.parametrize("name", ["sosmc", "sosmc_hga", "fosmc"])
def test_shipped_gains_are_the_paper_values(name):
    """Section IV: c = (17, 5, 5, 10), beta = (100, 8, 8, 0.3); IV.C: sigma_d = 0.1 and K, T."""
    g = params.load_gains(name)
    assert g.beta.as_tuple() == (100.0, 8.0, 8.0, 0.3)
    if isinstance(g, SOSMCGains | SOSMCHGAGains):
        assert g.c.as_tuple() == (17.0, 5.0, 5.0, 10.0)
    if isinstance(g, SOSMCHGAGains):
        assert g.hga.sigma_d == 0.1
        assert g.hga.gain.as_tuple() == (0.2, 0.01, 0.01, 0.088)
        assert g.hga.time_constant_s.as_tuple() == (0.04, 0.0004, 0.0004, 0.00007)


def test_shipped_scenarios_and_position_loop_load():
    assert isinstance(params.load_position_loop(), PositionLoopParams)
    s = {n: params.load_scenario(n) for n in ("s1", "s2", "s3")}
    assert all(sc.ts_s == 0.001 for sc in s.values())
    assert s["s1"].disturbances == () and s["s1"].initial.pos_offset_enu_m[2] == -1.0
    (d3,) = s["s2"].disturbances
    assert (d3.kind, d3.amplitude, d3.start_s, d3.stop_s, d3.channels) == (
        "pulse", 1.0, 0.0, 1.0, (19,))
    (d4,) = s["s3"].disturbances
    assert (d4.kind, d4.amplitude, d4.omega_rad_s, d4.channels) == (
        "sine", 2.5, 3.0, (20, 21, 22, 23, 24))
    assert s["s2"].trajectory.kind == "viviani"
    assert s["s2"].trajectory.omega_rad_s == pytest.approx(2 * math.pi / 20)


def test_scenario_path_by_name_or_file(tmp_path):
    assert params.scenario_path("s1") == PARAMS_DIR / "scenarios" / "s1.yaml"
    p = write(tmp_path, shipped("scenarios/s1.yaml"), "mine.yaml")
    assert params.load_scenario(str(p)).name == "s1"


def test_an_unknown_scenario_name_lists_the_known_ones():
    known = r"\(known: identify, s1, s2, s3, viviani"
    with pytest.raises(ParamError, match=r"unknown scenario 's9' " + known):
        params.scenario_path("s9")


def test_an_existing_file_is_a_scenario_path_whatever_its_suffix(tmp_path):
    """GIVEN ``--scenario README.md`` THEN the loader reads that file (and says it is not a
    scenario), instead of looking for README.md.yaml."""
    p = tmp_path / "README.md"
    p.write_text("# README\nsome prose, not a scenario\n")
    assert params.scenario_path(str(p)) == p
    with pytest.raises(ParamError, match="README.md: expected a mapping"):
        params.load_scenario(str(p))


def test_vehicle_by_name_path_or_default(tmp_path):
    src = (params.PARAMS_DIR / "vehicle.yaml").read_text()
    (tmp_path / "vehicle.yaml").write_text(src)
    (tmp_path / "vehicles").mkdir()
    (tmp_path / "vehicles" / "heavy.yaml").write_text(src.replace("mass_kg: 1.32", "mass_kg: 3.0"))
    assert params.load_vehicle(tmp_path).mass_kg == pytest.approx(1.32)
    assert params.load_vehicle(tmp_path, "heavy").mass_kg == pytest.approx(3.0)
    assert params.load_vehicle(tmp_path, str(tmp_path / "vehicles" / "heavy.yaml")).mass_kg == 3.0
    with pytest.raises(params.ParamError, match="unknown vehicle 'light'.*known: heavy"):
        params.load_vehicle(tmp_path, "light")


def test_unknown_controller_gains_is_a_param_error():
    with pytest.raises(ParamError, match="pid"):
        params.load_gains("pid")


# ---------------------------------------------------------------------------------------------
# Bad files: one error naming the file and the dotted key path
# ---------------------------------------------------------------------------------------------
def vehicle_with(**changes) -> dict:
    d = shipped("vehicle.yaml")
    d.update(changes)
    return d


def scenario_with(edit) -> dict:
    d = copy.deepcopy(shipped("scenarios/s2.yaml"))
    edit(d)
    return d


def test_missing_key(tmp_path):
    d = vehicle_with()
    del d["mass_kg"]
    msg = load_error(write(tmp_path, d), VehicleParams)
    assert "mass_kg" in msg and "missing" in msg


def test_missing_nested_key(tmp_path):
    d = shipped("gains/sosmc.yaml")
    del d["c"]["theta"]
    msg = load_error(write(tmp_path, d), SOSMCGains)
    assert "c.theta" in msg and "missing" in msg


def test_unknown_key(tmp_path):
    msg = load_error(write(tmp_path, vehicle_with(masss_kg=1.0)), VehicleParams)
    assert "masss_kg" in msg and "unknown" in msg


def test_unknown_nested_key(tmp_path):
    d = scenario_with(lambda d: d["trajectory"].update(radius_m=1.0))  # helix key on viviani
    msg = load_error(write(tmp_path, d), Scenario)
    assert "trajectory.radius_m" in msg and "unknown" in msg


@pytest.mark.parametrize("value", ["heavy", True, [1.32], None])
def test_wrong_type_for_a_number(tmp_path, value):
    msg = load_error(write(tmp_path, vehicle_with(mass_kg=value)), VehicleParams)
    assert "mass_kg" in msg and "number" in msg


@pytest.mark.parametrize("value", [1, 0, "yes", 1.0])
def test_wrong_type_for_a_bool(tmp_path, value):
    d = scenario_with(lambda d: d["initial"].update(at_reference_velocity=value))
    msg = load_error(write(tmp_path, d), Scenario)
    assert "initial.at_reference_velocity" in msg and "true or false" in msg


@pytest.mark.parametrize(("edit", "key"), [
    (lambda d: d.update(ts_s=0.5), "ts_s"),
    (lambda d: d.update(duration_s=0.0), "duration_s"),
    (lambda d: d["trajectory"].update(a_m=-1.0), "trajectory.a_m"),
    (lambda d: d["disturbances"][0].update(channels=[13]), "disturbances[0].channels[0]"),
    (lambda d: d["disturbances"][0].update(channels=[19, 26]), "disturbances[0].channels[1]"),
    (lambda d: d["disturbances"][0].update(stop_s=-1.0), "disturbances[0].stop_s"),
    (lambda d: d["initial"].update(euler_rad=[0.0, 4.0, 0.0]), "initial.euler_rad[1]"),
], ids=["ts", "duration", "a", "channel-low", "channel-high", "stop", "euler"])
def test_out_of_range(tmp_path, edit, key):
    msg = load_error(write(tmp_path, scenario_with(edit)), Scenario)
    assert key in msg and "must be" in msg


@pytest.mark.parametrize(("edit", "key"), [
    (lambda d: d["beta"].update(z=-100.0), "beta.z"),
    (lambda d: d["c"].update(phi=-5.0), "c.phi"),
    (lambda d: d["c"].update(psi=0.0), "c.psi"),
    (lambda d: d["hga"]["time_constant_s"].update(z=-0.04), "hga.time_constant_s.z"),
    (lambda d: d["hga"]["gain"].update(theta=-0.01), "hga.gain.theta"),
    (lambda d: d.update(reg_length_m=0.0), "reg_length_m"),
], ids=["beta<0", "c<0", "c=0", "T<0", "K<0", "delta=0"])
def test_gains_out_of_range_are_rejected(tmp_path, edit, key):
    """c, beta are positive constants (the paper); K/(Ts+1) needs K, T >= 0; delta > 0."""
    d = copy.deepcopy(shipped("gains/sosmc_hga.yaml"))
    edit(d)
    msg = load_error(write(tmp_path, d), SOSMCHGAGains)
    assert key in msg and "must be" in msg


def test_fosmc_negative_lambda_is_rejected(tmp_path):
    d = copy.deepcopy(shipped("gains/fosmc.yaml"))
    d["lam"]["z"] = -17.0
    msg = load_error(write(tmp_path, d), FOSMCGains)
    assert "lam.z" in msg and "must be" in msg


@pytest.mark.parametrize("value", [-1.32, 0.0, 1e9, float("nan"), float("inf")])
def test_out_of_range_or_non_finite_vehicle_number(tmp_path, value):
    msg = load_error(write(tmp_path, vehicle_with(mass_kg=value)), VehicleParams)
    assert "mass_kg" in msg and "must be" in msg


def test_pulse_stop_before_start(tmp_path):
    d = scenario_with(lambda d: d["disturbances"][0].update(start_s=2.0, stop_s=1.0))
    msg = load_error(write(tmp_path, d), Scenario)
    assert "disturbances[0].stop_s" in msg


def test_empty_channel_list(tmp_path):
    d = scenario_with(lambda d: d["disturbances"][0].update(channels=[]))
    msg = load_error(write(tmp_path, d), Scenario)
    assert "disturbances[0].channels" in msg


def test_unknown_trajectory_kind(tmp_path):
    d = scenario_with(lambda d: d["trajectory"].update(kind="spiral"))
    msg = load_error(write(tmp_path, d), Scenario)
    assert "trajectory.kind" in msg and "spiral" in msg


def test_unknown_disturbance_kind(tmp_path):
    d = scenario_with(lambda d: d["disturbances"][0].update(kind="step"))
    msg = load_error(write(tmp_path, d), Scenario)
    assert "disturbances[0].kind" in msg


@pytest.mark.parametrize("value", [[0.0, 0.0], [0.0, 0.0, 0.0, 0.0], 0.0])
def test_bad_list_length(tmp_path, value):
    d = scenario_with(lambda d: d["initial"].update(pos_offset_enu_m=value))
    msg = load_error(write(tmp_path, d), Scenario)
    assert "initial.pos_offset_enu_m" in msg


def test_invalid_yaml_names_file_and_line(tmp_path):
    text = "mass_kg: 1.32\ngravity_m_s2: 9.81\narm_length_m: [0.211\nthrust_coeff_n_s2: 1e-5\n"
    msg = load_error(write(tmp_path, text), VehicleParams)
    assert "line" in msg
    line = int(msg.split("line ")[1].split(",")[0].split(")")[0])
    assert 3 <= line <= 5  # the unclosed bracket opens on line 3


def test_invalid_yaml_tab_indentation(tmp_path):
    msg = load_error(write(tmp_path, "c:\n\tz: 17\n"), SOSMCGains)
    assert "line 2" in msg


@pytest.mark.parametrize("text", ["", "\n# only a comment\n"])
def test_empty_file(tmp_path, text):
    msg = load_error(write(tmp_path, text), VehicleParams)
    assert "empty" in msg


def test_top_level_not_a_mapping(tmp_path):
    load_error(write(tmp_path, "- 1\n- 2\n"), VehicleParams)


def test_missing_file_is_a_param_error(tmp_path):
    p = tmp_path / "nope.yaml"
    with pytest.raises(ParamError, match="nope.yaml"):
        load(p, VehicleParams)


@pytest.mark.parametrize(("plant", "key"), [
    ({"masss_kg": 1.5}, "plant.masss_kg"),
    ({"mass_kg": -1.0}, "plant.mass_kg"),
    ({"mass_kg": "heavy"}, "plant.mass_kg"),
    ({"omega_max_rad_s": True}, "plant.omega_max_rad_s"),
], ids=["key", "range", "type", "bool"])
def test_bad_plant_override(tmp_path, plant, key):
    d = scenario_with(lambda d: d.update(plant=plant))
    msg = load_error(write(tmp_path, d), Scenario)
    assert key in msg


def test_plant_override_applies_to_the_plant_only(tmp_path):
    """GIVEN plant: {mass_kg: 1.5} THEN plant_params gives the vehicle with m = 1.5 kg and every
    other field unchanged; the nominal vehicle object is not modified."""
    d = scenario_with(lambda d: d.update(plant={"mass_kg": 1.5, "izz_kg_m2": 0.03}))
    sc = load(write(tmp_path, d), Scenario)
    v = params.load_vehicle()
    p = plant_params(v, sc)
    assert (p.mass_kg, p.izz_kg_m2) == (1.5, 0.03)
    assert p.ixx_kg_m2 == v.ixx_kg_m2 and v.mass_kg == 1.32
    assert plant_params(v, params.load_scenario("s1")) is v
