"""GIVEN a synthetic flight with known errors written as smc-offboard would log it, WHEN it is
read back, THEN the metrics are the closed-form ones and equal compute_metrics on the samples."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from smclog_helpers import A_X, B_Z, C_Y, DURATION_S, E_PSI, known_history

from smc_offboard.analysis.metrics import compute_metrics
from smc_offboard.logs.evaluate import evaluate
from smc_offboard.logs.synthetic import FlightSpec, write_flight
from smc_offboard.wire.flight_modes import MAV_AUTOPILOT_ARDUPILOTMEGA

KNOWN_RMSE = {"x": A_X / math.sqrt(2), "y": C_Y, "z": B_Z / math.sqrt(3), "psi": E_PSI}


def _flight(tmp_path: Path, spec: FlightSpec | None = None) -> Path:
    path = tmp_path / "flight.tlog"
    write_flight(path, known_history(), spec or FlightSpec())
    return path


def test_smc_arrays_give_the_closed_form_rmse(tmp_path: Path) -> None:
    ev = evaluate(_flight(tmp_path))
    assert ev.metrics is not None and ev.extra["source"] == "SMC arrays"
    for k, v in KNOWN_RMSE.items():
        assert ev.metrics["rmse"][k] == pytest.approx(v, rel=1e-4), k
    assert ev.metrics["duration_s"] == pytest.approx(DURATION_S)
    assert ev.metrics["scenario"] == "synthetic" and ev.metrics["controller"] == "sosmc"
    assert ev.metrics["actuator"] == "mavlink:actuator" and ev.metrics["control_rate_hz"] == 100.0
    assert ev.problems == [] and ev.exit_code == 0


def test_metrics_from_the_log_equal_the_live_metrics_on_the_same_samples(
        tmp_path: Path) -> None:
    h = known_history()
    live = compute_metrics(h, "synthetic", "sosmc")
    ev = evaluate(_flight(tmp_path))
    assert ev.metrics is not None
    for group in ("rmse", "iae", "settle_s", "chattering", "thrust_n"):
        for k, v in live[group].items():
            got = ev.metrics[group][k]
            assert (got is None) == (v is None), (group, k)
            if v is not None:
                assert got == pytest.approx(v, rel=1e-6, abs=1e-9), (group, k)
    assert ev.metrics["saturated_fraction"] == pytest.approx(live["saturated_fraction"])
    assert_allclose(ev.history["sigma_z"], h["sigma_z"])


def test_plain_telemetry_against_position_target_gives_the_closed_form_rmse(
        tmp_path: Path) -> None:
    ev = evaluate(_flight(tmp_path, FlightSpec(smc_arrays=False, position_target=True)))
    assert ev.metrics is not None and ev.extra["source"] == "POSITION_TARGET_LOCAL_NED"
    for k, v in KNOWN_RMSE.items():
        assert ev.metrics["rmse"][k] == pytest.approx(v, rel=1e-4), k
    assert math.isnan(ev.metrics["chattering"]["thrust"])
    assert set(ev.not_computed) == {"chattering", "thrust_n", "saturated_fraction"}


def test_telemetry_is_decoded_into_the_paper_frames(tmp_path: Path) -> None:
    h = known_history()
    ev = evaluate(_flight(tmp_path, FlightSpec(autopilot=MAV_AUTOPILOT_ARDUPILOTMEGA)))
    tel = ev.telemetry
    assert tel is not None and tel.base == "attitude"
    flying = tel.history["t_s"] >= 3.0  # after the disarmed lead
    for c in ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "p", "q", "r"):
        assert_allclose(tel.history[c][flying], h[c], atol=2e-6, err_msg=c)
    assert_allclose(np.angle(np.exp(1j * (tel.history["psi"][flying] - h["psi"]))), 0,
                    atol=2e-6)
    assert [s.label for s in ev.structure.offboard] == ["GUIDED"]


def test_the_smc_run_lines_telemetry_up_on_the_scenario_clock(tmp_path: Path) -> None:
    ev = evaluate(_flight(tmp_path))
    assert ev.smc is not None
    assert ev.smc.clock_offset_s == pytest.approx(FlightSpec().boot_at_start_s, abs=1e-3)
    assert ev.smc.t0_s == pytest.approx(FlightSpec().lead_s, abs=1e-6)


def test_a_start_marker_cut_at_50_bytes_drops_its_last_field_and_says_so(
        tmp_path: Path) -> None:
    ev = evaluate(_flight(tmp_path, FlightSpec(cut_marker=True)))
    assert ev.metrics is not None
    assert ev.metrics["scenario"] == "synthetic" and ev.metrics["controller"] == "sosmc"
    assert ev.metrics["actuator"] == "" and "control_rate_hz" not in ev.metrics
    assert any("was cut at 50 bytes: 'outp'" in p for p in ev.problems)
