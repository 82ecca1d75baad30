"""SITL parameter schema and the MAVLink parameter table built from it."""

from __future__ import annotations

import dataclasses

import pytest
from smc_sitl.config import ParamTable, load_sitl, param_entries

from smc_offboard.core.params import PARAMS_DIR, load_gains, load_vehicle
from smc_offboard.core.params_check import ParamError


@pytest.fixture
def table():
    return ParamTable(load_sitl(), load_vehicle(), {"SIM_RX_DROPPED": 0})


def test_table_names_unique_short_and_from_schema(table):
    names = table.names()
    assert len(names) == len(set(names))
    assert all(0 < len(n) <= 16 for n in names)
    assert {"COM_OF_LOSS_T", "COM_OBL_ACT", "MC_ROLL_P", "MPC_XY_VEL_P_ACC", "SIM_HOME_LAT",
            "SIM_MASS", "SIM_RX_DROPPED"} <= set(names)
    # every schema field with a parameter name is in the table, with its value
    cfg = load_sitl()
    for e in param_entries():
        obj = cfg
        for k in e.path:
            obj = getattr(obj, k)
        assert table.get(e.name) == obj


def test_set_checks_like_the_loader(table):
    assert table.set("COM_OF_LOSS_T", 0.3) is None
    assert table.get("COM_OF_LOSS_T") == 0.3
    assert table.config.offboard.loss_timeout_s == 0.3
    why = table.set("COM_OF_LOSS_T", 0.0)
    assert why.startswith("PARAM_SET COM_OF_LOSS_T: loss_timeout_s: must be > 0")
    assert table.get("COM_OF_LOSS_T") == 0.3
    assert "integer" in table.set("COM_OBL_ACT", 0.5)
    assert "<= 2" in table.set("COM_OBL_ACT", 3.0)
    assert table.set("COM_OBL_ACT", 1.0) is None and table.get("COM_OBL_ACT") == 1
    assert "read-only" in table.set("SIM_RATE", 500.0)
    assert "read-only" in table.set("SIM_MASS", 2.0)
    assert table.get("SIM_MASS") == 1.32
    assert "finite" in table.set("MC_ROLL_P", float("nan"))
    assert table.get("NOPE") is None


def _copy_params(tmp_path):
    (tmp_path / "gains").mkdir()
    for f in ("vehicle.yaml", "sitl.yaml", "gains/px4_cascade.yaml"):
        (tmp_path / f).write_text((PARAMS_DIR / f).read_text())


def _edit(path, old, new):
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new))


def test_bad_sitl_yaml_names_file_and_key(tmp_path):
    _copy_params(tmp_path)
    _edit(tmp_path / "sitl.yaml", "loss_timeout_s: 1.0", "loss_timeout_s: -1.0")
    with pytest.raises(ParamError, match=r"sitl\.yaml: offboard\.loss_timeout_s: must be > 0"):
        load_sitl(tmp_path)


def test_inner_loop_gains_come_from_the_px4_cascade_gains_file(tmp_path):
    # GIVEN the shipped files  THEN the SITL's MC_* / MPC_* values are the px4_cascade gains
    cfg = load_sitl()
    gains = load_gains("px4_cascade")
    assert (cfg.attitude, cfg.position) == (gains.attitude, gains.position)
    assert cfg.cascade == gains
    # WHEN a gain in the gains file is out of range  THEN the error names that file and key
    _copy_params(tmp_path)
    _edit(tmp_path / "gains" / "px4_cascade.yaml", "roll_p: 6.5", "roll_p: -6.5")
    with pytest.raises(ParamError,
                       match=r"gains/px4_cascade\.yaml: attitude\.roll_p: must be >= 0"):
        load_sitl(tmp_path)
    # WHEN sitl.yaml still carries an attitude: section  THEN it is an unknown key there
    _edit(tmp_path / "gains" / "px4_cascade.yaml", "roll_p: -6.5", "roll_p: 6.5")
    with (tmp_path / "sitl.yaml").open("a") as f:
        f.write("attitude:\n  roll_p: 6.5\n")
    with pytest.raises(ParamError, match=r"sitl\.yaml: attitude: unknown key"):
        load_sitl(tmp_path)


def test_table_order_is_unchanged():
    # GIVEN the schema  THEN the MC_* and MPC_* rows sit between SIM_SPAWN_YAW and SIM_BAT_V,
    # in declaration order, as before the gains moved to smc_offboard.core.params
    names = [e.name for e in param_entries()]
    i, j = names.index("SIM_SPAWN_YAW"), names.index("SIM_BAT_V")
    assert names[i + 1:j] == [
        "MC_ROLL_P", "MC_PITCH_P", "MC_YAW_P", "MC_ROLLRATE_P", "MC_ROLLRATE_I",
        "MC_ROLLRATE_D", "MC_PITCHRATE_P", "MC_PITCHRATE_I", "MC_PITCHRATE_D", "MC_YAWRATE_P",
        "MC_YAWRATE_I", "MC_YAWRATE_D", "MC_RATE_INT_LIM", "MC_ROLLRATE_MAX",
        "MC_PITCHRATE_MAX", "MC_YAWRATE_MAX", "MPC_XY_P", "MPC_Z_P", "MPC_XY_VEL_P_ACC",
        "MPC_XY_VEL_I_ACC", "MPC_XY_VEL_D_ACC", "MPC_Z_VEL_P_ACC", "MPC_Z_VEL_I_ACC",
        "MPC_Z_VEL_D_ACC", "MPC_XY_VEL_MAX", "MPC_Z_VEL_MAX_UP", "MPC_Z_VEL_MAX_DN",
        "MPC_TILTMAX_AIR", "MPC_ACC_INT_LIM", "MPC_VELD_LP"]


def test_config_is_frozen():
    cfg = load_sitl()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.offboard.loss_timeout_s = 3.0  # type: ignore[misc]
