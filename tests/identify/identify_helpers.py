"""Identification flights of the built-in SITL (lockstep) with the excitation on the default law,
through the offboard's Python entry point; the vehicle files' own ratios, computed here from
their YAML (not by the identifier)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from smc_offboard.cli.offboard import main as offboard_main
from smc_offboard.control import excitation, make_controller
from smc_offboard.core import params
from smc_offboard.offboard import control_loop

HERE = Path(__file__).resolve().parent
HOLDOUT = HERE / "holdout-30.yaml"
#: ``<repo>/../shared/data/logs`` (as tests/logs/smclog_helpers.py).
SHARED_LOGS = HERE.parents[1].parent / "shared" / "data" / "logs"


def scenario_file(tmp: Path, output: str) -> Path:
    """The identification hover as a scenario file the offboard's --scenario takes."""
    sc = excitation.identification_scenario(excitation.schedule(output))
    path = tmp / "identify.yaml"
    path.write_text(yaml.safe_dump({
        "name": sc.name, "description": sc.description, "duration_s": sc.duration_s,
        "ts_s": sc.ts_s, "trajectory": {"kind": "hover", "pos_enu_m": list(
            sc.trajectory.pos_enu_m)}}))
    return path


def fly(tmp: Path, vehicle: Path, params_dir: Path, output: str = "actuator",
        conditions: str | None = None) -> Path:
    """One identification flight from the ground (PX4 1.13 personality, ``output``); its tlog.

    The seam: the offboard's law factory (``control_loop.make_controller``) returns the law
    wrapped in :class:`~smc_offboard.control.excitation.IdentificationExcitation`."""
    bursts = excitation.schedule(output)

    def factory(name, gains, veh, loop):  # type: ignore[no-untyped-def]
        return excitation.IdentificationExcitation(make_controller(name, gains, veh, loop), veh,
                                                   output, bursts)

    out = tmp / "flight"
    argv = ["--sitl", "--lockstep", "--px4-version", "1.13", "--output", output, "--vehicle",
            str(vehicle), "--params", str(params_dir), "--scenario", str(scenario_file(
                tmp, output)), "--out", str(out), "--json", "--quiet", "--no-figures"]
    if conditions:
        argv += ["--conditions", conditions]
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(control_loop, "make_controller", factory)
        rc = offboard_main(argv)
    assert rc == 0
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
