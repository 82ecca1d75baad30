"""Loopback, real time: default stream rates per link (+-20 %), SET_MESSAGE_INTERVAL."""

from __future__ import annotations

import time
from collections import Counter

import pytest
from sitl_client import mav

pytestmark = pytest.mark.loopback

WINDOW_S = 2.0

# PX4 SITL: px4-rc.mavlink's GCS link ("normal" mode + its 50 Hz streams), the API link
# ("onboard" mode); mavlink_main.cpp streams_mode_normal / streams_mode_onboard
GCS = {"ATTITUDE": 50, "ATTITUDE_QUATERNION": 50, "LOCAL_POSITION_NED": 50,
       "ATTITUDE_TARGET": 50, "SERVO_OUTPUT_RAW": 50, "GLOBAL_POSITION_INT": 50,
       "POSITION_TARGET_LOCAL_NED": 50, "GPS_RAW_INT": 5, "VFR_HUD": 4}
API = {"ATTITUDE": 100, "ATTITUDE_QUATERNION": 50, "LOCAL_POSITION_NED": 30,
       "ATTITUDE_TARGET": 10, "SERVO_OUTPUT_RAW": 10, "SYS_STATUS": 5,
       "EXTENDED_SYS_STATE": 5, "HIGHRES_IMU": 50, "ODOMETRY": 30, "GLOBAL_POSITION_INT": 50,
       "GPS_RAW_INT": 10, "VFR_HUD": 10, "ALTITUDE": 10, "POSITION_TARGET_LOCAL_NED": 10}


def count(client, seconds: float) -> Counter:
    client.drain()
    c: Counter = Counter()
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        m = client.conn.recv_match(blocking=True, timeout=0.05)
        if m is not None:
            c[m.get_type()] += 1
    return c


def test_default_stream_rates_per_link(start_sitl):
    s = start_sitl()
    for client, expected, slow in ((s.gcs, GCS, ("SYS_STATUS", "EXTENDED_SYS_STATE")),
                                   (s.api, API, ())):
        got = count(client, WINDOW_S)
        for name, hz in expected.items():
            rate = got[name] / WINDOW_S
            assert abs(rate - hz) <= 0.2 * hz, f"{client.name} {name}: {rate} Hz, want {hz}"
        for name in slow:  # 1 Hz streams: one or two per 2 s window... or three at the edges
            assert 1 <= got[name] <= 3, f"{client.name} {name}: {got[name]}"
        assert 1 <= got["ESTIMATOR_STATUS"] <= 3 + 2 * (client is s.api)  # 0.5 / 1 Hz
        if client is s.gcs:  # HIGHRES_IMU and ODOMETRY are API-link streams only
            assert got["HIGHRES_IMU"] == 0 and got["ODOMETRY"] == 0
            assert got["ALTITUDE"] in (1, 2, 3)  # 1 Hz


def test_set_message_interval_changes_and_disables_a_stream(start_sitl):
    s = start_sitl()
    att = mav.MAVLINK_MSG_ID_ATTITUDE
    # WHEN the API link asks for ATTITUDE at 20 Hz  THEN it gets 20 Hz there, GCS keeps 50
    assert s.api.set_interval(att, 50_000) == mav.MAV_RESULT_ACCEPTED
    assert count(s.api, WINDOW_S)["ATTITUDE"] / WINDOW_S == pytest.approx(20, rel=0.2)
    assert count(s.gcs, 1.0)["ATTITUDE"] == pytest.approx(50, rel=0.2)
    # AND GET_MESSAGE_INTERVAL reports it
    assert s.api.command(mav.MAV_CMD_GET_MESSAGE_INTERVAL, att) == mav.MAV_RESULT_ACCEPTED
    assert s.api.recv("MESSAGE_INTERVAL", 2.0).interval_us == 50_000
    # WHEN 250 Hz is asked for a stream that is off by default  THEN 250 Hz
    assert s.gcs.set_interval(mav.MAVLINK_MSG_ID_HIGHRES_IMU, 4_000) == mav.MAV_RESULT_ACCEPTED
    assert count(s.gcs, 1.0)["HIGHRES_IMU"] == pytest.approx(250, rel=0.2)
    # WHEN -1  THEN off; WHEN 0  THEN back to the default
    assert s.api.set_interval(att, -1) == mav.MAV_RESULT_ACCEPTED
    assert count(s.api, 0.5)["ATTITUDE"] == 0
    assert s.api.set_interval(att, 0) == mav.MAV_RESULT_ACCEPTED
    assert count(s.api, 1.0)["ATTITUDE"] == pytest.approx(100, rel=0.2)
    # an unknown message id is refused
    assert s.api.set_interval(60000, 1000) == mav.MAV_RESULT_DENIED


def test_stream_rate_parameters_change_the_defaults(start_sitl):
    s = start_sitl()
    # WHEN SR_API_ATT is set to 20 Hz  THEN the API link streams ATTITUDE at 20 Hz, GCS at 50
    s.api.conn.mav.param_set_send(1, 1, b"SR_API_ATT", 20.0, mav.MAV_PARAM_TYPE_REAL32)
    assert s.api.recv("PARAM_VALUE", 2.0, lambda m: m.param_id == "SR_API_ATT"
                      ).param_value == pytest.approx(20.0)
    assert count(s.api, WINDOW_S)["ATTITUDE"] / WINDOW_S == pytest.approx(20, rel=0.2)
    assert count(s.gcs, 1.0)["ATTITUDE"] == pytest.approx(50, rel=0.2)
    # AND SET_MESSAGE_INTERVAL 0 ("default") now means the new default
    assert s.api.set_interval(mav.MAVLINK_MSG_ID_ATTITUDE, 0) == mav.MAV_RESULT_ACCEPTED
    assert count(s.api, 1.0)["ATTITUDE"] == pytest.approx(20, rel=0.25)


@pytest.mark.parametrize(("version", "served"), [("1.13", True), ("1.15", False)])
def test_actuator_control_target_is_served_by_px4_1_13_only(start_sitl, version, served):
    """PX4 1.13 streams ACTUATOR_CONTROL_TARGET (actuator_controls_0) on request; PX4 1.14
    removed actuator_controls and the stream with it (PX4 PR #20837): SET_MESSAGE_INTERVAL of
    it is refused there and nothing comes."""
    s = start_sitl("--px4-version", version)
    act = mav.MAVLINK_MSG_ID_ACTUATOR_CONTROL_TARGET
    want = mav.MAV_RESULT_ACCEPTED if served else mav.MAV_RESULT_DENIED
    assert s.api.set_interval(act, 20_000) == want
    got = count(s.api, 1.0)["ACTUATOR_CONTROL_TARGET"]
    assert (got >= 40) if served else (got == 0), got
