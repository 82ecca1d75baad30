"""``estimate.replay``: a recorded flight's estimate error added to the truth (issue 21). The
loader's checks, the model's alignment and interpolation against hand-computed values, the batch
engine's refusal, and the shipped series against the shared ULogs they come from."""

from __future__ import annotations

import dataclasses as dc
import gzip
from pathlib import Path

import numpy as np
import pytest
from test_batch import setup as sample

from smc_offboard.batch.estimate import EstimateArrays
from smc_offboard.cli.sim import main as smc_sim
from smc_offboard.conditions import EstimateModel, load_conditions, stream
from smc_offboard.conditions.replay import load_series
from smc_offboard.conditions.schema import EstimateConditions, ReplayConditions
from smc_offboard.core import params
from smc_offboard.core.types import VehicleState

SHARED_LOGS = Path(__file__).resolve().parents[2] / "shared" / "data" / "logs"
REPLAYS = ("sosmc_hw-rates-viviani", "sosmc_hw-attitude-s1", "px4_cascade-position-viviani")


def _series(path: Path, rows: list[list[float]]) -> Path:
    """A replay CSV: time 0, 0.01, ...; the 12 errors of each row."""
    text = "# t,x,...\n" + "".join(
        ",".join(str(v) for v in [0.01 * i, *r]) + "\n" for i, r in enumerate(rows))
    path.write_text(text)
    return path


def _conditions(tmp_path: Path, replay: str) -> Path:
    d = tmp_path / "conditions"
    d.mkdir(exist_ok=True)
    (d / "rp.yaml").write_text(f"estimate:\n  replay:\n{replay}")
    return d / "rp.yaml"


def _row(k: float) -> list[float]:
    """Errors k, 2k, ..., 12k (each column its own)."""
    return [k * (j + 1) for j in range(12)]


# ------------------------------------------------------------------------------- loader
def test_a_series_relative_to_the_file_is_found_and_made_absolute(tmp_path):
    f = _conditions(tmp_path, "    series: e.csv\n")
    _series(f.parent / "e.csv", [_row(0.0), _row(1.0)])
    c = load_conditions(str(f), tmp_path)
    assert c.estimate.replay == ReplayConditions(str((f.parent / "e.csv").resolve()), "takeoff")
    assert not c.ideal


@pytest.mark.parametrize("replay,words", [
    ("    series: missing.csv\n", ("estimate.replay.series", "no such file 'missing.csv'")),
    ("    serie: e.csv\n", ("estimate.replay.serie", "unknown key")),
    ("    series: e.csv\n    align: landing\n", ("estimate.replay.align", "must be one of")),
    ("    series: bad.csv\n", ("estimate.replay.series", "13 columns")),
])
def test_a_bad_replay_is_one_line_naming_the_file_and_the_key(tmp_path, replay, words):
    f = _conditions(tmp_path, replay)
    _series(f.parent / "e.csv", [_row(0.0), _row(1.0)])
    (f.parent / "bad.csv").write_text("0,1,2\n0.01,1,2\n")
    with pytest.raises(params.ParamError) as exc:
        load_conditions(str(f), tmp_path)
    msg = str(exc.value)
    assert msg.startswith(f"{f}: ") and "\n" not in msg
    for w in words:
        assert w in msg


def test_smc_sim_exits_2_with_one_line_on_a_missing_series(tmp_path, capsys):
    f = _conditions(tmp_path, "    series: missing.csv\n")
    assert smc_sim(["run", "--conditions", str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "estimate.replay.series" in err, err


def test_the_batch_engine_refuses_a_replay_in_one_line(tmp_path):
    f = _conditions(tmp_path, "    series: e.csv\n")
    _series(f.parent / "e.csv", [_row(0.0), _row(1.0)])
    s = sample(conditions=load_conditions(str(f), tmp_path))
    with pytest.raises(params.ParamError, match="estimate.replay .* not supported by the batch"):
        EstimateArrays.of([s], 0.004, 10)


# -------------------------------------------------------------------------------- model
def _state(t: float, z: float) -> VehicleState:
    return VehicleState(t, (1.0, 2.0, z), (0.1, 0.2, 0.3), (0.01, 0.02, 0.03),
                        (0.4, 0.5, 0.6), (0.7, 0.8, 0.9))


def _model(tmp_path: Path, align: str) -> EstimateModel:
    path = _series(tmp_path / "e.csv", [_row(0.0), _row(1e-3), _row(3e-3)])
    cfg = EstimateConditions(replay=ReplayConditions(str(path), align))
    return EstimateModel(cfg, stream(0, "estimate"))


def _error(m: EstimateModel, t: float, z: float) -> np.ndarray:
    truth = _state(t, z)
    m.push(truth)
    e = m.estimate(t)
    return np.array([*e.pos_enu_m, *e.vel_enu_m_s, *e.euler_rad, *e.rates_flu_rad_s]) - [
        *truth.pos_enu_m, *truth.vel_enu_m_s, *truth.euler_rad, *truth.rates_flu_rad_s]


def test_the_error_is_held_on_the_ground_and_replayed_from_the_take_off(tmp_path):
    """GIVEN errors 0, 1e-3 k, 3e-3 k at 0, 10, 20 ms (column k = 1..12) WHEN the truth sits
    at z 0.05 until 2.0 s and is 0.16 m (over 0.1 above its first) from 2.0 s THEN the error is
    row 0 until then, 2e-3 k at 2.015 s (half-way rows 1 and 2), 3e-3 k at 5 s (held)."""
    m = _model(tmp_path, "takeoff")
    k = np.arange(1, 13)
    for t in (0.0, 1.0, 1.99):
        assert _error(m, t, 0.05) == pytest.approx(0 * k, abs=1e-12)
    assert _error(m, 2.0, 0.16) == pytest.approx(0 * k, abs=1e-12)
    assert _error(m, 2.015, 0.2) == pytest.approx(2e-3 * k, abs=1e-12)
    assert _error(m, 5.0, 1.0) == pytest.approx(3e-3 * k, abs=1e-12)


def test_align_start_replays_from_the_first_state(tmp_path):
    m = _model(tmp_path, "start")
    k = np.arange(1, 13)
    assert _error(m, 3.0, 1.0) == pytest.approx(0 * k, abs=1e-12)
    assert _error(m, 3.005, 1.0) == pytest.approx(0.5e-3 * k, abs=1e-12)


def test_the_euler_rates_carry_the_body_rate_error(tmp_path):
    m = _model(tmp_path, "start")
    m.push(_state(0.0, 1.0))
    m.estimate(0.0)
    e = m.estimate(0.02)
    assert e.euler_rates_rad_s == pytest.approx((0.7 + 0.030, 0.8 + 0.033, 0.9 + 0.036))


# ----------------------------------------------------------------- the shipped series
@pytest.mark.parametrize("name", REPLAYS)
def test_each_replay_condition_loads_and_zeroes_the_random_model(name):
    c = load_conditions(f"px4-sih-replay-{name}")
    base = load_conditions("px4-sih")
    assert c.link == base.link and c.seed == base.seed
    assert dc.replace(c.estimate, replay=ReplayConditions(),
                      bias_time_constant_s=0.0, bias_order=1) == EstimateConditions()
    assert Path(c.estimate.replay.series).name == f"px4-v1.15-sih-{name}.csv.gz"


@pytest.mark.parametrize("name", REPLAYS)
def test_each_shipped_series_is_its_ulog_s_error(name):
    """The series against the ULog's own est - truth, recomputed here from the log's topics at
    the series' times: position less its mean on the ground before take-off."""
    from pyulog import ULog

    c = load_conditions(f"px4-sih-replay-{name}")
    with gzip.open(c.estimate.replay.series, "rt") as fh:
        assert f"px4-v1.15-sih-{name}.ulg" in fh.readline()
    data = np.loadtxt(c.estimate.replay.series, delimiter=",")
    u = ULog(str(SHARED_LOGS / f"px4-v1.15-sih-{name}.ulg"),
             ["vehicle_local_position", "vehicle_local_position_groundtruth"])
    est, tru = (next(d.data for d in u.data_list if d.name == n and d.multi_id == 0)
                for n in ("vehicle_local_position", "vehicle_local_position_groundtruth"))
    t_tru = tru["timestamp"] * 1e-6
    t_off = t_tru[np.flatnonzero(-tru["z"] > -tru["z"][0] + 0.1)[0]]
    ground = (t_tru < t_off - 1.0) & (t_tru >= t_off - 6.0)
    at = t_off + data[:, 0]
    for col, (ned, sign) in zip((1, 2, 3, 5), (("y", 1), ("x", 1), ("z", -1), ("vx", 1)),
                                strict=True):
        e = sign * (np.interp(t_tru, est["timestamp"] * 1e-6, est[ned]) - tru[ned])
        want = np.interp(at, t_tru, e) - (e[ground].mean() if col <= 3 else 0.0)
        assert np.sqrt(np.mean((data[:, col] - want) ** 2)) < 0.01, (name, ned)
    assert load_series(c.estimate.replay.series).duration_s == pytest.approx(data[-1, 0])
