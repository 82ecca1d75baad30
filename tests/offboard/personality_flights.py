"""The personality-fidelity flights (issue 21, ``test_personality_fidelity*.py``): the real
autopilots' figures, the flights the tests need and how each is flown, and the two checks. One
test file per autopilot, each flying only its autopilot's flights, so that a parallel run
(pytest-xdist, ``--dist loadfile``) flies the two autopilots on two workers."""

from __future__ import annotations

import concurrent.futures
import json
import os
import shutil
import statistics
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

#: The recorded estimate error each PX4 row is flown with (``params/conditions/px4-sih-replay-
#: *.yaml``): its own flight's ULog where the shared logs hold it (the rows of :data:`TLOGS`),
#: else the ULog of the same path (section 6 holds s1 only as attitude, the Viviani path only as
#: rates; section 5's ``smc-offboard-*-s1`` ULogs are the sosmc_hga flights of 2026-12-15, which
#: never tracked: none of the table's rows).
REPLAY = {
    ("px4", "sosmc_hw", "rates", "viviani"): "px4-sih-replay-sosmc_hw-rates-viviani",
    ("px4", "sosmc_hw", "attitude", "viviani"): "px4-sih-replay-sosmc_hw-rates-viviani",
    ("px4", "sosmc_hw", "attitude", "s1"): "px4-sih-replay-sosmc_hw-attitude-s1",
    ("px4", "sosmc_hw", "rates", "s1"): "px4-sih-replay-sosmc_hw-attitude-s1",
    ("px4", "sosmc_hga", "rates", "s1"): "px4-sih-replay-sosmc_hw-attitude-s1",
    ("px4", "px4_cascade", "position", "viviani"): "px4-sih-replay-px4_cascade-position-viviani",
}

#: The PX4 row with no recording of its own nor of its controller on its path (PX4's position
#: control in s1: its flight is not in the logs): which error the real flight met is unknown,
#: so it is flown through every recording and scored by the median per axis. Through one
#: recording alone its x spans 0.23-0.37 m (the real flight: 0.217).
UNRECORDED = ("px4", "px4_cascade", "position", "s1")
RECORDINGS = sorted(set(REPLAY.values()))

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


#: autopilot, controller, output, scenario, as flown, conditions
Flight = tuple[str, str, str, str, bool, str]


def row_flights(key: tuple[str, str, str, str]) -> list[Flight]:
    """How a row of the table is flown: the law as flown then, on the autopilot's fitted
    conditions, with PX4's recorded estimate error (:data:`REPLAY`; every recording for
    :data:`UNRECORDED`)."""
    if key == UNRECORDED:
        return [(*key, False, r) for r in RECORDINGS]
    return [(*key, key[1] == "sosmc_hw", REPLAY.get(key, AUTOPILOT[key[0]][1]))]


def flights(autopilot: str) -> list[Flight]:
    """Every flight the autopilot's tests need: its table's rows, and the shipped law and the
    autopilot's own position control for the goals (on the fitted random conditions, the
    world campaigns fly)."""
    rows = [f for k in REAL if k[0] == autopilot for f in row_flights(k)]
    goals = [(autopilot, c, o, s, False, AUTOPILOT[autopilot][1]) for s in ("viviani", "s1")
             for c, o in (("px4_cascade", "position"), ("sosmc_hw", "rates"))]
    return sorted(set(rows + goals))


def _fly(root: Path, flight: Flight) -> dict[str, float]:
    """``smc-offboard --sitl`` from the ground on the personality and its fitted conditions,
    in a process of its own (its lockstep wait without the poll: ``offboard_child``): the
    telemetry RMSE x / y / z. PX4 with ``--no-land``: the landing comes after the scored phase
    and scores nothing (the same figures to the last digit with or without it), and it was a
    sixth of each flight's CPU. Not ArduCopter: its personality refuses the hold that
    ``--no-land`` asks for (exit 1)."""
    autopilot, controller, output, scenario, as_flown, conditions = flight
    argv = AUTOPILOT[autopilot][0]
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
    """Issue 21's criterion: every row of the autopilot's table flown on its personality
    (:func:`row_flights`; the median over them) gives each axis within 1.5x of the real
    flight's RMSE (or within 10 mm where both are under 20 mm). PX4's rows replay a recorded
    estimate error: the random model (``px4-sih``) spreads 1.5-4x per axis over seeds on a
    20-40 s flight, wider than the tolerance (docs/results.md, "The personalities against the
    real autopilots")."""
    outside = {}
    for key in sorted(k for k in REAL if k[0] == autopilot):
        runs = [flown[f] for f in row_flights(key)]
        for axis, r in zip(("x", "y", "z"), real(key), strict=True):
            ratio = _ratio(statistics.median(run[axis] for run in runs), r)
            if not 1 / 1.5 <= ratio <= 1.5:
                outside[(*key[1:], axis)] = round(ratio, 2)
    assert not outside, outside


def check_sosmc_hw_beats_position_control(autopilot: str, scenario: str, ratio: float,
                                          flown: dict[Flight, dict[str, float]]) -> None:
    """The shipped law's max-axis RMSE at most ``ratio`` times the autopilot's own position
    control's; on the Viviani path also at most 0.1 m."""
    conditions = AUTOPILOT[autopilot][1]
    base = flown[(autopilot, "px4_cascade", "position", scenario, False, conditions)]
    law = flown[(autopilot, "sosmc_hw", "rates", scenario, False, conditions)]
    worst = max(law[k] for k in ("x", "y", "z"))
    assert worst <= ratio * max(base[k] for k in ("x", "y", "z")), (law, base)
    if scenario == "viviani":
        assert worst <= 0.1, law
