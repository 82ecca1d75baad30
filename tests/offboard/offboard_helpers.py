"""Helpers shared by the offboard tests."""

from __future__ import annotations

import json
import os
import shutil
import struct
from pathlib import Path
from typing import Any

import numpy as np
import yaml

os.environ.setdefault("MAVLINK20", "1")  # before pymavlink picks its wire version
from pymavlink import mavutil  # noqa: E402

from smc_offboard.cli.offboard import main  # noqa: E402
from smc_offboard.core import params  # noqa: E402


def fast_ekf(root: Path, lockstep_params: Path) -> Path:
    """``lockstep_params`` with the ArduCopter personality's EKF origin and position estimate
    after 1.0 / 1.5 s (instead of the shared log's 20 / 41.5 s)."""
    d = root / "params"
    shutil.copytree(lockstep_params, d)
    path = d / "ardupilot.yaml"
    data = yaml.safe_load(path.read_text())
    data["ekf"].update(origin_s=1.0, warmup_s=1.5)
    path.write_text(yaml.safe_dump(data))
    return d


def short_scenario(tmp_path: Path, name: str, duration_s: float) -> Path:
    """A copy of the shipped scenario ``name`` cut to ``duration_s``."""
    d = yaml.safe_load((params.PARAMS_DIR / "scenarios" / f"{name}.yaml").read_text())
    d["duration_s"] = duration_s
    p = tmp_path / f"{name}_{duration_s:g}s.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


#: MAV_PARAM_TYPE
REAL32, INT32 = 9, 6


def param_value_args(name: str, value: float, ptype: int, bytewise: bool) -> tuple:
    """PARAM_VALUE's fields as an autopilot sends them: PX4 puts an integer's bytes into the
    float (bytewise), ArduPilot casts it."""
    v = float(value)
    if bytewise and ptype == INT32:
        v = struct.unpack("<f", struct.pack("<i", int(value)))[0]
    return name.encode(), v, ptype, 1, 0


def serve_params(mav, msg, table: dict[str, tuple[float, int]], bytewise: bool,
                 sets: list | None = None) -> bool:
    """Answer PARAM_REQUEST_READ (by name; unknown names are not answered, as PX4 and
    ArduPilot do) and PARAM_SET (store, echo PARAM_VALUE); True if ``msg`` was one of them."""
    kind = msg.get_type()
    if kind not in ("PARAM_REQUEST_READ", "PARAM_SET"):
        return False
    name = msg.param_id.rstrip("\x00") if isinstance(msg.param_id, str) else (
        msg.param_id.decode().rstrip("\x00"))
    if kind == "PARAM_SET" and name in table:
        ptype = table[name][1]
        v = msg.param_value
        if bytewise and ptype == INT32:
            v = struct.unpack("<i", struct.pack("<f", v))[0]
        table[name] = (float(v), ptype)
        if sets is not None:
            sets.append((name, float(v)))
    if name in table:
        mav.param_value_send(*param_value_args(name, *table[name], bytewise))
    return True


def fly_s3_from_the_ground(capsys: Any, tmp_path: Path, argv: list[str],
                           autopilot: int) -> tuple[dict[str, Any], float]:
    """``smc-offboard --sitl ARGV`` on s3 cut to 8 s from the ground: exit 0, completed,
    landed and disarmed (the autopilot's last HEARTBEAT, MAV_AUTOPILOT ``autopilot``). Returns
    the metrics and the RMS roll/pitch error to the law's attitude reference (rad)."""
    out = tmp_path / "flight"
    rc = main(["--sitl", *argv, "--scenario", str(short_scenario(tmp_path, "s3", 8.0)),
               "--json", "--quiet", "--no-figures", "--out", str(out)])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    m = json.loads(captured.out.strip().splitlines()[-1])
    assert m["completed"]
    assert not last_heartbeat_armed(out / "flight.tlog", autopilot)
    h = np.load(out / "history.npz")
    e_att = np.concatenate([h["phi"] - h["phi_ref"], h["theta"] - h["theta_ref"]])
    return m, float(np.sqrt(np.mean(e_att**2)))


def last_heartbeat_armed(tlog: Path, autopilot: int) -> bool:
    """The armed flag of the last HEARTBEAT of the autopilot (component 1, MAV_AUTOPILOT
    ``autopilot``) in ``tlog``; fails if there is none."""
    m = mavutil.mavlink_connection(str(tlog))
    armed = None
    while (msg := m.recv_match(type="HEARTBEAT")) is not None:
        if msg.get_srcComponent() == 1 and msg.autopilot == autopilot:
            armed = bool(msg.base_mode & 128)
    assert armed is not None, "no autopilot HEARTBEAT in the log"
    return armed
