"""SITL parameter schema and the MAVLink parameter table built from it."""

from __future__ import annotations

import dataclasses

import pytest
from smc_sitl.config import ParamTable, load_sitl, param_entries

from smc_offboard.params import PARAMS_DIR, ParamError, load_vehicle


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
    assert "<= 1" in table.set("COM_OBL_ACT", 2.0)
    assert table.set("COM_OBL_ACT", 1.0) is None and table.get("COM_OBL_ACT") == 1
    assert "read-only" in table.set("SIM_RATE", 500.0)
    assert "read-only" in table.set("SIM_MASS", 2.0)
    assert table.get("SIM_MASS") == 1.32
    assert "finite" in table.set("MC_ROLL_P", float("nan"))
    assert table.get("NOPE") is None


def test_bad_sitl_yaml_names_file_and_key(tmp_path):
    for f in ("vehicle.yaml", "sitl.yaml"):
        (tmp_path / f).write_text((PARAMS_DIR / f).read_text())
    text = (tmp_path / "sitl.yaml").read_text().replace("loss_timeout_s: 1.0",
                                                         "loss_timeout_s: -1.0")
    (tmp_path / "sitl.yaml").write_text(text)
    with pytest.raises(ParamError, match=r"sitl\.yaml: offboard\.loss_timeout_s: must be > 0"):
        load_sitl(tmp_path)


def test_config_is_frozen():
    cfg = load_sitl()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.offboard.loss_timeout_s = 3.0  # type: ignore[misc]
