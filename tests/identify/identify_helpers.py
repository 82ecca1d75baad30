"""Identification flights of the built-in SITL (lockstep): ``smc-offboard --identify`` through
its Python entry point; the vehicle files' own ratios, computed here from
their YAML (not by the identifier)."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import yaml

from smc_offboard.cli.offboard import main as offboard_main
from smc_offboard.core import params

HERE = Path(__file__).resolve().parent


def _lagged_holdout() -> Path:
    """``params/vehicles/holdout-30.yaml`` (every Pelican parameter 30 % off) with what the
    Pelican lacks for the identification to find: a 30 ms motor lag, linear drag 0.3 N s/m and
    rotational damping 0.01 N m s/rad (30 % of the Pelican's zeros would be zeros)."""
    v = yaml.safe_load(params.vehicle_path("holdout-30").read_text())
    v.update(motor_time_constant_s=0.03, drag_linear_n_s_m=[0.3, 0.3, 0.3],
             damping_nm_s_rad=[0.01, 0.01, 0.01])
    path = Path(tempfile.mkdtemp(prefix="smc-identify-")) / "holdout-30-lagged.yaml"
    path.write_text(yaml.safe_dump(v))
    return path


HOLDOUT = _lagged_holdout()
#: ``<repo>/../shared/data/logs`` (as tests/logs/smclog_helpers.py).
SHARED_LOGS = HERE.parents[1].parent / "shared" / "data" / "logs"


def fly(tmp: Path, vehicle: Path, params_dir: Path, output: str = "actuator",
        conditions: str | None = None, px4_version: str = "1.13") -> Path:
    """One ``smc-offboard --identify`` flight from the ground (the PX4 ``px4_version``
    personality, ``output``); its tlog."""
    out = tmp / "flight"
    argv = ["--sitl", "--lockstep", "--identify", "--px4-version", px4_version, "--output",
            output, "--vehicle", str(vehicle), "--params", str(params_dir), "--out", str(out),
            "--json", "--quiet", "--no-figures"]
    if conditions:
        argv += ["--conditions", conditions]
    assert offboard_main(argv) == 0
    assert json.loads((out / "metrics.json").read_text())["completed"]
    return out / "flight.tlog"


def file_ratios(path: Path) -> dict[str, float]:
    """What an identification must recover, from the vehicle file's numbers alone: full-scale
    thrust 4 b W^2, roll / pitch torque l b W^2, yaw torque 2 d W^2 (the "+" normalisation)."""
    v = yaml.safe_load(path.read_text())
    w2 = v["omega_max_rad_s"] ** 2
    thrust = 4 * v["thrust_coeff_n_s2"] * w2
    arm = v["arm_length_m"] * v["thrust_coeff_n_s2"] * w2
    yaw = 2 * v["drag_coeff_nm_s2"] * w2
    return {"hover_fraction": v["mass_kg"] * v["gravity_m_s2"] / thrust,
            "thrust_eff": thrust / v["mass_kg"], "torque_eff_x": arm / v["ixx_kg_m2"],
            "torque_eff_y": arm / v["iyy_kg_m2"], "torque_eff_z": yaw / v["izz_kg_m2"],
            "tau": v["motor_time_constant_s"]}


def shipped(name: str) -> Path:
    return params.vehicle_path(name)
