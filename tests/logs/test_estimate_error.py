"""smc-log estimate: the error statistics on synthetic errors of known parameters, on the shared
PX4 SIH ULog and ArduCopter SITL log against the raw topics, the estimate's self-inconsistency
(v_est - d(p_est)/dt) on a synthetic log and on the shared ULog, and the bad inputs."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from smclog_helpers import SHARED_LOGS

from smc_offboard.cli.log import main
from smc_offboard.logs import estimate_error as ee
from smc_offboard.logs.estimate_logs import EstimateInputs, estimate_report, read_inputs

PX4_ULG = SHARED_LOGS / "px4-v1.15-sih-sosmc_hw-rates-viviani.ulg"
AP_BIN = SHARED_LOGS / "arducopter-sitl-sosmc_hw-rates-viviani.bin"


def _gauss_markov(rng: np.random.Generator, n: int, dt: float, tau: float,
                  std: float) -> np.ndarray:
    a = math.exp(-dt / tau)
    w = rng.normal(0.0, std * math.sqrt(1 - a * a), n)
    b = np.empty(n)
    b[0] = rng.normal(0.0, std)
    for i in range(1, n):
        b[i] = a * b[i - 1] + w[i]
    return b


def test_known_offset_white_noise_and_gauss_markov_are_recovered() -> None:
    # GIVEN 1200 s at 100 Hz of offset 0.2 + white 0.05 + Gauss-Markov (tau 5 s, std 0.1).
    # The white part also holds the walk's content faster than 0.5 s (about 0.013 here, 0.2 x
    # walk / sqrt(1/s)), so sigma is chosen well above it.
    rng = np.random.default_rng(21)
    dt, n, tau, gm_std, sigma, offset = 0.01, 120_000, 5.0, 0.1, 0.05, 0.2
    e = offset + rng.normal(0.0, sigma, n) + _gauss_markov(rng, n, dt, tau, gm_std)
    # WHEN its statistics and schema values are taken
    a = ee.axis_error(e, dt)
    vals = ee.schema_values({"pos": [a, a, a]})
    # THEN they match the generator within the record's sampling error
    assert a.mean == pytest.approx(offset, abs=0.03)  # 3 x std of the mean of a 5 s GM
    assert a.std == pytest.approx(math.hypot(gm_std, sigma), rel=0.1)
    assert a.rms == pytest.approx(math.sqrt(a.mean ** 2 + a.std ** 2), rel=1e-9)
    assert a.white == pytest.approx(sigma, rel=0.06)
    assert a.tau_s == pytest.approx(tau, rel=0.25)
    assert vals["bias_time_constant_s"] == a.tau_s
    walk = gm_std * math.sqrt(2.0 / tau)
    assert vals["pos_bias_walk_m_sqrt_s"][0] == pytest.approx(walk, rel=0.25)
    assert vals["pos_sigma_m"][0] == a.white and vals["pos_offset_m"][0] == a.mean


def test_white_noise_has_no_correlation_time_and_a_constant_no_white_part() -> None:
    rng = np.random.default_rng(1)
    w = ee.axis_error(rng.normal(0.0, 0.5, 20_000), 0.01)
    assert w.tau_s <= 0.01 and w.white == pytest.approx(0.5, rel=0.03)
    c = ee.axis_error(np.full(1000, 0.3), 0.01)
    assert (c.mean, c.std, c.tau_s, c.white) == pytest.approx((0.3, 0.0, 0.0, 0.0), abs=1e-12)


def test_attitude_error_is_wrapped_across_pi() -> None:
    t = np.linspace(0.0, 10.0, 1001)
    est, tru = np.full((1001, 1), 3.1), np.full((1001, 1), -3.1)
    e, dt = ee.error_on_grid((0.0, 10.0), t, est, t, tru, angle=True)
    assert dt == pytest.approx(0.01) and np.allclose(e, 6.2 - 2 * math.pi)


def test_schema_values_leave_out_what_was_not_measured() -> None:
    a = ee.AxisError(0.1, 0.2, 0.3, 4.0, 0.01, 100)
    vals = ee.schema_values({"pos": [a] * 3, "att": [a] * 3})
    assert "rate_sigma_rad_s" not in vals and "vel_sigma_m_s" not in vals
    assert vals["att_bias_walk_rad_sqrt_s"][0] == pytest.approx(
        math.sqrt((0.2 ** 2 - 0.01 ** 2) * 2 / 4.0))


def _ulog_topic(u: object, name: str) -> dict[str, np.ndarray]:
    return next(d.data for d in u.data_list if d.name == name and d.multi_id == 0)  # type: ignore


def test_px4_sih_east_error_equals_the_raw_topics() -> None:
    from pyulog import ULog

    r = estimate_report(read_inputs(PX4_ULG))
    u = ULog(str(PX4_ULG), message_name_filter_list=[
        "vehicle_local_position", "vehicle_local_position_groundtruth", "vehicle_status"])
    start = u.start_timestamp * 1e-6
    est, gt = (_ulog_topic(u, n) for n in ("vehicle_local_position",
                                          "vehicle_local_position_groundtruth"))
    st = _ulog_topic(u, "vehicle_status")
    offboard = st["timestamp"][st["nav_state"] == 14] * 1e-6 - start
    a, b = r["window_s"]
    assert offboard[0] <= a and b <= offboard[-1] and b - a > 40
    # east = NED y, on the truth's samples (the slower series), the estimate interpolated
    tg = gt["timestamp"] * 1e-6 - start
    m = (tg >= a) & (tg <= b)
    e = np.interp(tg[m], est["timestamp"] * 1e-6 - start, est["y"]) - gt["y"][m]
    x = r["axes"]["pos"]["x"]
    assert (x["mean"], x["std"], x["rms"]) == pytest.approx(
        (e.mean(), e.std(), np.sqrt(np.mean(e * e))), rel=1e-9)
    d = e - e.mean()
    ac = np.array([np.dot(d[: len(d) - k], d[k:]) for k in range(400)]) / np.dot(d, d)
    assert x["tau_s"] == pytest.approx(np.argmax(ac < math.exp(-1)) * 0.02, abs=0.021)
    box = np.convolve(e, np.ones(25) / 25, mode="same")
    assert x["white"] == pytest.approx(np.std((e - box)[13:-13]), rel=1e-6)
    assert r["gps"]["rate_hz"] == pytest.approx(8.0, abs=0.1)
    assert r["ground"]["z_origin_offset_m"] == pytest.approx(-1.6, abs=0.1)
    assert set(r["axes"]) == {"pos", "vel", "att", "rate"}


def test_arducopter_up_error_equals_the_raw_messages() -> None:
    inp = read_inputs(AP_BIN)
    r = estimate_report(inp)
    from smc_offboard.logs.dataflash import _Index

    ix = _Index(AP_BIN, None)
    x1, s2 = ix.decode("XKF1"), ix.decode("SIM2")
    ix.close()
    assert x1 is not None and s2 is not None
    c0 = x1["C"] == 0
    off = inp.pairs["pos"][0][0] - (x1["TimeUS"][c0][0] * 1e-6)  # log t - boot
    tx = x1["TimeUS"][c0] * 1e-6 + off
    a, b = r["window_s"]
    m = (tx >= a) & (tx <= b)
    e = -x1["PD"][c0][m] - np.interp(tx[m], s2["TimeUS"] * 1e-6 + off, -s2["PD"])
    z = r["axes"]["pos"]["z"]
    assert (z["mean"], z["std"]) == pytest.approx((e.mean(), e.std()), rel=1e-9)
    assert z["mean"] == pytest.approx(-0.0995, abs=0.002)  # /tmp/diag_ap: -0.0994
    assert "rate" in r["not_measured"] and r["gps"]["rate_hz"] == pytest.approx(5.0, abs=0.1)


def test_inconsistency_of_a_drifting_offset_and_a_velocity_bias_is_c_minus_the_drift_rate(
        ) -> None:
    # GIVEN a log-like flight: truth at 250 Hz on a circle with a climb, the estimate at 125 Hz
    # (timestamps jittered by up to 1 ms) with p_est = truth + r t + A sin(2 pi f t) (a slow
    # offset drift of mean rate r over the window's three periods of f) and v_est = truth + c
    rng = np.random.default_rng(5)
    r, c, amp, f = np.array([0.02, -0.03, 0.005]), np.array([-0.01, 0.04, 0.015]), 0.05, 0.05
    om, w = 2 * math.pi * f, (10.0, 70.0)

    def truth(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        a = 0.6 * t
        p = np.column_stack([2 * np.cos(a), 2 * np.sin(a), 5 + 0.01 * t])
        return p, np.column_stack([-1.2 * np.sin(a), 1.2 * np.cos(a), np.full_like(t, 0.01)])

    t_tru = np.arange(0.0, 80.0, 0.004)
    t_est = np.arange(0.0, 80.0, 0.008) + rng.uniform(-0.001, 0.001, 10_000)
    p_tru, v_tru = truth(t_tru)
    p0, v0 = truth(t_est)
    drift = np.outer(t_est, r) + amp * np.sin(om * t_est)[:, None]
    p_est, v_est = p0 + drift, v0 + c
    inp = EstimateInputs(Path("synthetic.ulg"), "ulog", None,
                         {"pos": (t_est, p_est, t_tru, p_tru), "vel": (t_est, v_est, t_tru, v_tru)},
                         {"pos": "est vs truth", "vel": "est vs truth"},
                         {"all": w, "offboard": None, "armed": None})
    # WHEN the report is taken over the window
    rep = estimate_report(inp, "all")
    # THEN the mean is c - r, and the std that of -A om cos(om t) through the 0.5 s boxcar
    assert rep["inconsistency_mean_m_s"] == pytest.approx(list(c - r), abs=2e-4)
    wd = rep["inconsistency"]["moving_average_s"]
    assert wd == pytest.approx(0.5, abs=0.005)
    sd = amp * om * abs(math.sin(math.pi * f * wd) / (math.pi * f * wd)) / math.sqrt(2)
    assert rep["inconsistency_std_m_s"] == pytest.approx([sd] * 3, rel=0.02)
    # and the truth is consistent with itself
    tru = ee.inconsistency(w, t_tru, p_tru, t_tru, v_tru)
    assert tru is not None and np.allclose(tru.mean + tru.std, 0.0, atol=1e-4)


def test_px4_sih_inconsistency_equals_the_raw_topics() -> None:
    from pyulog import ULog

    r = estimate_report(read_inputs(PX4_ULG))
    u = ULog(str(PX4_ULG), message_name_filter_list=["vehicle_local_position"])
    lp = _ulog_topic(u, "vehicle_local_position")
    t = lp["timestamp"] * 1e-6 - u.start_timestamp * 1e-6
    a, b = r["window_s"]
    m = (t >= a) & (t <= b)
    t = t[m]
    # ENU from NED: (y, x, -z)
    p = np.column_stack([lp["y"][m], lp["x"][m], -lp["z"][m]])
    v = np.column_stack([lp["vy"][m], lp["vx"][m], -lp["vz"][m]])
    dt = float(np.median(np.diff(t)))
    assert np.ptp(np.diff(t)) < 1e-4  # evenly spaced: a moving average of samples is one in time
    mean = v.mean(axis=0) - (p[-1] - p[0]) / (t[-1] - t[0])
    assert r["inconsistency_mean_m_s"] == pytest.approx(list(mean), abs=3e-4)
    n = int(round(0.5 / dt))
    box = np.ones(n) / n
    ma_v = np.column_stack([np.convolve(v[:, i], box, mode="valid") for i in range(3)])
    ma_p = np.column_stack([np.convolve(p[:, i], box, mode="valid") for i in range(3)])
    eps = ma_v - np.gradient(ma_p, dt, axis=0)
    assert r["inconsistency_std_m_s"] == pytest.approx(list(eps.std(axis=0)), rel=1e-3)
    # the estimate's velocity and position disagree by far more than the truth's (zero)
    assert min(r["inconsistency_std_m_s"]) > 0.05


def test_arducopter_inconsistency_mean_matches_the_hand_analysis_sign_and_size() -> None:
    # /tmp/diag_ap vel_consistency.py: over the scored phase (boot 53.405-93.405 s) the
    # displacement rate minus mean v_est was +0.0229 (E) / +0.0160 (N) m/s
    inp = read_inputs(AP_BIN)
    from smc_offboard.logs.dataflash import _Index

    ix = _Index(AP_BIN, None)
    x1 = ix.decode("XKF1")
    ix.close()
    assert x1 is not None
    off = inp.pairs["pos"][0][0] - x1["TimeUS"][x1["C"] == 0][0] * 1e-6  # log t - boot
    t_p, p = inp.pairs["pos"][:2]
    t_v, v = inp.pairs["vel"][:2]
    inc = ee.inconsistency((53.405 + off, 93.405 + off), t_p, p, t_v, v)
    assert inc is not None
    assert inc.mean[:2] == pytest.approx([-0.0229, -0.0160], abs=5e-4)


def test_cli_prints_the_figures_and_one_json_object_last(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["estimate", str(AP_BIN), "--json"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    obj = json.loads(out[-1])
    est = obj["logs"][0]["conditions"]["estimate"]
    assert {"pos_sigma_m", "pos_offset_m", "bias_time_constant_s"} <= set(est)
    assert any("pos_bias_walk_m_sqrt_s" in line for line in out[:-1])
    log = obj["logs"][0]
    assert len(log["inconsistency_mean_m_s"]) == 3 and len(log["inconsistency_std_m_s"]) == 3
    assert any("inconsistency v_est - d(p_est)/dt" in line for line in out[:-1])


@pytest.mark.parametrize("name, says", [
    ("px4-hexa-real-posctl-2022-06-02.tlog", "no ground truth"),
    ("px4-pyulog-sample.ulg", "no ground truth"),
])
def test_a_log_without_ground_truth_is_one_line_and_exit_2(
        name: str, says: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["estimate", str(SHARED_LOGS / name)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and name in err[0] and says in err[0]


def test_missing_empty_and_not_a_log_are_one_line_and_exit_2(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    empty = tmp_path / "empty.ulg"
    empty.write_bytes(b"")
    junk = tmp_path / "junk.bin"
    junk.write_bytes(b"MZ\x90\x00" + bytes(200))
    for p in (tmp_path / "nope.ulg", empty, junk):
        assert main(["estimate", str(p)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and p.name in err[0] and "Traceback" not in err[0]


def test_no_segment_of_the_asked_kind_is_one_line_and_exit_2(
        capsys: pytest.CaptureFixture[str]) -> None:
    name = "px4-v1.15-sih-smc-offboard-rates-s1.ulg"  # README: never left the ground
    rc = main(["estimate", str(SHARED_LOGS / name)])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "did not fly" in err


def test_replay_out_writes_the_series_a_conditions_file_replays(tmp_path, capsys) -> None:
    """``--replay-out`` on the shared ULog: the series a conditions file's estimate.replay
    loads, equal to the one shipped for that flight (itself checked against the ULog's topics
    in test_conditions_replay); with two LOGs, one line and exit 2."""
    from smc_offboard.conditions import load_conditions
    from smc_offboard.conditions.replay import load_series

    out = tmp_path / "viviani.csv.gz"
    assert main(["estimate", str(PX4_ULG), "--replay-out", str(out)]) == 0
    assert f"replay series: {out}" in capsys.readouterr().out
    shipped = load_conditions("px4-sih-replay-sosmc_hw-rates-viviani").estimate.replay.series
    got, want = load_series(str(out)), load_series(shipped)
    assert got.dt_s == want.dt_s and len(got.rows) == len(want.rows)
    assert np.allclose(got.rows, want.rows, rtol=1e-5, atol=1e-6)
    assert main(["estimate", str(PX4_ULG), str(PX4_ULG), "--replay-out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--replay-out" in err[0] and "one LOG" in err[0], err
