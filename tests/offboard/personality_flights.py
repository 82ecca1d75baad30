"""The personality-fidelity flights (issue 21, ``test_personality_fidelity*.py``): the real
autopilots' figures, the flights the tests need and how each is flown, and the two checks. One
test file per autopilot, each flying only its autopilot's flights, so that a parallel run
(pytest-xdist, ``--dist loadfile``) flies the two autopilots on two workers."""

from __future__ import annotations

import concurrent.futures
import json
import math
import os
import shutil
import subprocess
from functools import cache
from pathlib import Path

import yaml
from offboard_child import OFFBOARD

os.environ.setdefault("MAVLINK20", "1")
from smc_offboard.cli.log import main as smc_log  # noqa: E402
from smc_offboard.core.params import PARAMS_DIR  # noqa: E402

SHARED_LOGS = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "logs"

#: RMSE x / y / z [m] of the estimate against the reference on the real autopilots: the issue's
#: table (flights of the day of section 6 of the shared logs' README; where the flight is in the
#: logs, :func:`real` takes the log's own figure).
REAL: dict[tuple[str, str, str, str], tuple[float, float, float]] = {
    ("px4", "sosmc_hw", "rates", "s1"): (0.185, 0.320, 0.174),
    ("px4", "sosmc_hw", "attitude", "s1"): (0.172, 0.326, 0.163),
    ("px4", "sosmc_hw", "rates", "viviani"): (0.122, 0.344, 0.059),
    ("px4", "sosmc_hw", "attitude", "viviani"): (0.122, 0.326, 0.057),
    ("px4", "sosmc_hga", "rates", "s1"): (0.244, 0.335, 0.360),
    ("px4", "px4_cascade", "position", "s1"): (0.217, 0.393, 0.272),
    ("px4", "px4_cascade", "position", "viviani"): (0.179, 0.503, 0.151),
    ("ardupilot", "sosmc_hw", "rates", "s1"): (0.027, 0.028, 0.143),
    ("ardupilot", "sosmc_hw", "attitude", "s1"): (0.023, 0.026, 0.142),
    ("ardupilot", "sosmc_hw", "rates", "viviani"): (0.026, 0.024, 0.001),
    ("ardupilot", "sosmc_hw", "attitude", "viviani"): (0.025, 0.018, 0.001),
    ("ardupilot", "sosmc_hga", "rates", "s1"): (0.037, 0.033, 0.224),
}

#: The rows whose flight is in the shared logs: the offboard's own tlog of it.
TLOGS = {
    ("px4", "sosmc_hw", "rates", "viviani"): "px4-v1.15-sih-sosmc_hw-rates-viviani.tlog",
    ("px4", "sosmc_hw", "attitude", "s1"): "px4-v1.15-sih-sosmc_hw-attitude-s1.tlog",
    ("px4", "px4_cascade", "position", "viviani"):
        "px4-v1.15-sih-px4_cascade-position-viviani.tlog",
    ("ardupilot", "sosmc_hw", "rates", "viviani"): "arducopter-sitl-sosmc_hw-rates-viviani.tlog",
    ("ardupilot", "sosmc_hw", "attitude", "s1"): "arducopter-sitl-sosmc_hw-attitude-s1.tlog",
}

AUTOPILOT = {
    "px4": (["--px4-version", "1.15", "--vehicle", "px4-sihsim-quadx"], "px4-sih"),
    "ardupilot": (["--autopilot", "ardupilot", "--vehicle", "ardupilot-quad",
                   "--set-guid-options"], "ardupilot-sitl"),
}


@cache
def from_log(name: str) -> tuple[float, float, float]:
    """What ``smc-log report --json`` scores on the offboard's tlog of a real flight."""
    import contextlib
    import io
    import tempfile

    buf = io.StringIO()
    with tempfile.TemporaryDirectory() as out, contextlib.redirect_stdout(buf):
        assert smc_log(["report", str(SHARED_LOGS / name), "--out", out, "--json"]) == 0
    obj = json.loads(buf.getvalue().strip().splitlines()[-1])
    return tuple(obj["rmse"][k] for k in ("x", "y", "z"))  # type: ignore[return-value]


def real(key: tuple[str, str, str, str]) -> tuple[float, float, float]:
    """The real autopilot's RMSE: from the shared log where the flight is there, else the
    issue's table."""
    return from_log(TLOGS[key]) if key in TLOGS else REAL[key]


def flight_params(root: Path, as_flown: bool) -> Path:
    """The shipped params/ for a lockstep flight: no polling spin, ArduCopter's EKF ready at
    1.5 s (the real one took 41.6 s; it changes nothing in the air), and, ``as_flown``,
    ``sosmc_hw`` as it flew on 2026-12-24 (no H13b drag model, no H15b velocity bias, the
    position corrected at 3 rad/s)."""
    d = root / ("as_flown" if as_flown else "shipped")
    if d.exists():
        return d
    shutil.copytree(PARAMS_DIR, d)
    edits = {"sitl.yaml": lambda y: y["rates"].update(lockstep_spin_us=0.0),
             "ardupilot.yaml": lambda y: y["ekf"].update(origin_s=1.0, warmup_s=1.5)}
    if as_flown:
        edits["gains/sosmc_hw.yaml"] = lambda y: y.update(
            obs_pos_bw_rad_s=3.0, obs_vel_bias_bw_rad_s=0.0, drag_model=False)
    for name, edit in edits.items():
        data = yaml.safe_load((d / name).read_text())
        edit(data)
        (d / name).write_text(yaml.safe_dump(data))
    return d


Flight = tuple[str, str, str, str, bool]  # autopilot, controller, output, scenario, as flown


def flights(autopilot: str) -> list[Flight]:
    """Every flight the autopilot's tests need: its table's rows with the law as flown, and the
    shipped law and the autopilot's own position control for the goals."""
    rows = [(*k, k[1] == "sosmc_hw") for k in REAL if k[0] == autopilot]
    goals = [(autopilot, c, o, s, False) for s in ("viviani", "s1")
             for c, o in (("px4_cascade", "position"), ("sosmc_hw", "rates"))]
    return sorted(set(rows + goals))


def _fly(root: Path, flight: Flight) -> dict[str, float]:
    """``smc-offboard --sitl`` from the ground on the personality and its fitted conditions,
    in a process of its own (its lockstep wait without the poll: ``offboard_child``): the
    telemetry RMSE x / y / z. PX4 with ``--no-land``: the landing comes after the scored phase
    and scores nothing (the same figures to the last digit with or without it), and it was a
    sixth of each flight's CPU. Not ArduCopter: its personality refuses the hold that
    ``--no-land`` asks for (exit 1)."""
    autopilot, controller, output, scenario, as_flown = flight
    argv, conditions = AUTOPILOT[autopilot]
    out = root / "-".join(map(str, flight))
    params_dir = flight_params(root, as_flown)
    done = subprocess.run([*OFFBOARD, "--sitl", *argv, "--controller", controller, "--output",
                           output, "--scenario", scenario, "--conditions", conditions,
                           "--params", str(params_dir), "--quiet", "--no-figures",
                           *(["--no-land"] if autopilot == "px4" else []), "--out", str(out)],
                          capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    m = json.loads((out / "metrics.json").read_text())
    assert m["completed"], flight
    return m["telemetry_rmse"]


def _ratio(got: float, expected: float) -> float:
    """got / expected, with both under 20 mm counted as equal where within 10 mm."""
    if got < 0.02 and expected < 0.02 and abs(got - expected) <= 0.01:
        return 1.0
    return got / expected




def fly_all(root: Path, autopilot: str) -> dict[Flight, dict[str, float]]:
    """All of the autopilot's :func:`flights`, two at a time (lockstep: the figures do not
    depend on it), under ``root``."""
    flight_params(root, True)
    flight_params(root, False)
    plan = flights(autopilot)
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        return dict(zip(plan, pool.map(lambda f: _fly(root, f), plan), strict=True))


def check_flies_as_the_real_autopilot_did(autopilot: str,
                                          flown: dict[Flight, dict[str, float]]) -> None:
    """Every row of the autopilot's table flown on its personality (the law as flown then):
    every axis within 2x of the real flight's, and the geometric mean of the ratios over the
    rows and axes within 1.25x. Not the issue's 1.5x per cell: two independent 20-40 s draws of
    an estimate error that decorrelates in 4 s differ by that much alone (the real PX4 flights'
    own x: 0.12 on the Viviani path, 0.17-0.24 in s1, in the same world), README."""
    ratios = {}
    for key in sorted(k for k in REAL if k[0] == autopilot):
        got = flown[(*key, key[1] == "sosmc_hw")]
        for axis, r in zip(("x", "y", "z"), real(key), strict=True):
            ratios[(*key[1:], axis)] = _ratio(got[axis], r)
    outside = {k: round(v, 2) for k, v in ratios.items() if not 0.5 <= v <= 2.0}
    assert not outside, outside
    gmean = math.exp(sum(math.log(v) for v in ratios.values()) / len(ratios))
    assert 1 / 1.25 <= gmean <= 1.25, (gmean, ratios)


def check_sosmc_hw_beats_position_control(autopilot: str, scenario: str, ratio: float,
                                          flown: dict[Flight, dict[str, float]]) -> None:
    """The shipped law's max-axis RMSE at most ``ratio`` times the autopilot's own position
    control's; on the Viviani path also at most 0.1 m."""
    base = flown[(autopilot, "px4_cascade", "position", scenario, False)]
    law = flown[(autopilot, "sosmc_hw", "rates", scenario, False)]
    worst = max(law[k] for k in ("x", "y", "z"))
    assert worst <= ratio * max(base[k] for k in ("x", "y", "z")), (law, base)
    if scenario == "viviani":
        assert worst <= 0.1, law
