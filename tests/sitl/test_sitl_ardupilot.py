"""``smc-sitl --autopilot ardupilot``: ArduCopter's identity, links, EKF warm-up, modes,
parameters and guided targets, checked through the real protocol (pymavlink over TCP and UDP)
against ArduPilot's source (cited per test) and the shared log of the real ArduCopter SITL
(``arducopter-sitl-smc-offboard-rates-s1``: HEARTBEAT base_mode 81 / 209 / 217, the STATUSTEXTs,
the PARM defaults)."""

from __future__ import annotations

import math
import os
import shutil
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402
from smc_sitl.mavlink_decode import decode, decode_ardupilot  # noqa: E402
from smc_sitl.mavlink_inbound import GuidedStopIn, SetpointIn  # noqa: E402
from smc_sitl.personalities.ardupilot.flight import climb_rate  # noqa: E402

from smc_offboard.core.params import PARAMS_DIR  # noqa: E402

mav = mavutil.mavlink
GUIDED, LAND, STABILIZE = 4, 9, 0
#: the SITL free-runs at this many times real time (``--speed``): the flights, the EKF's
#: warm-up and GUID_TIMEOUT are checked on simulated time stamps (``time_boot_ms``), the wall
#: clock only bounds the waits; the warm-up timeline test runs at 1 (its order is wall time),
#: the GUID_TIMEOUT flight at 2 (its targets stream on the wall clock)
SPEED = 4.0


@pytest.fixture(scope="module")
def fast_params(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """params/ with the EKF's origin at 4 s and its position at 6 s of simulated time."""
    d = tmp_path_factory.mktemp("ap") / "params"
    shutil.copytree(PARAMS_DIR, d)
    y = d / "ardupilot.yaml"
    text = y.read_text()
    for key, v in (("origin_s", "4.0"), ("warmup_s", "6.0")):
        lines = [ln if not ln.startswith(f"  {key}:") else f"  {key}: {v}"
                 for ln in text.splitlines()]
        text = "\n".join(lines) + "\n"
    y.write_text(text)
    return d


class Ap:
    """A running ``smc-sitl --autopilot ardupilot --tcp 0`` and a pymavlink TCP client."""

    def __init__(self, params: Path, *args: str, speed: float = SPEED) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "smc_sitl.cli", "--autopilot", "ardupilot", "--tcp", "0",
             "--quiet", "--params", str(params), "--vehicle", "ardupilot-quad", "--speed",
             f"{speed:g}", *args],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert self.proc.stdout is not None
        self.url = self.proc.stdout.readline().strip()
        assert self.url.startswith("tcp:127.0.0.1:"), self.url
        self.conn = mavutil.mavlink_connection(self.url, source_system=255,
                                               source_component=190)
        self.texts: list[str] = []
        #: wall time each message type (and each STATUSTEXT text) was first seen
        self.first: dict[str, float] = {}
        self.count: dict[str, int] = {}

    def recv(self, types: str | list[str], timeout: float = 5.0, cond=None):  # noqa: ANN001
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            m = self.conn.recv_match(blocking=True, timeout=0.2)
            if m is None:
                continue
            self.first.setdefault(m.get_type(), time.monotonic())
            self.count[m.get_type()] = self.count.get(m.get_type(), 0) + 1
            if m.get_type() == "STATUSTEXT":
                self.texts.append(m.text)
                self.first.setdefault(m.text, time.monotonic())
            want = [types] if isinstance(types, str) else types
            if m.get_type() in want and (cond is None or cond(m)):
                return m
        return None

    def command(self, cmd: int, *p: float, timeout: float = 5.0) -> int | None:
        q = list(p) + [0.0] * (7 - len(p))
        self.conn.mav.command_long_send(1, 1, cmd, 0, *q)
        ack = self.recv("COMMAND_ACK", timeout, lambda m: m.command == cmd)
        return None if ack is None else int(ack.result)

    def mode(self, number: int) -> int | None:
        return self.command(mav.MAV_CMD_DO_SET_MODE, 1, number)

    def arm(self, arm: bool = True) -> int | None:
        return self.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1 if arm else 0)

    def param_set(self, name: str, value: float, ptype: int = mav.MAV_PARAM_TYPE_REAL32):
        self.conn.mav.param_set_send(1, 1, name.encode(), value, ptype)
        return self.recv("PARAM_VALUE", 5.0, lambda m: m.param_id == name)

    def wait_text(self, text: str, timeout: float = 10.0) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if any(text in t for t in self.texts):
                return True
            self.recv("STATUSTEXT", 0.3)
        return any(text in t for t in self.texts)

    def close(self) -> None:
        self.conn.close()
        self.proc.terminate()
        try:
            _, err = self.proc.communicate(timeout=5)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            _, err = self.proc.communicate()
        assert "Traceback" not in err, err


@pytest.fixture
def ap(fast_params: Path) -> Iterator[Ap]:
    a = Ap(fast_params)
    yield a
    a.close()


# --------------------------------------------------------------------------------- pure
def test_climb_rate_stick_is_arducopters_formula() -> None:
    """GCS_MAVLink_Copter.cpp: 0.5 holds, above climbs up to WPNAV_SPEED_UP, below descends up
    to WPNAV_SPEED_DN, linear; out-of-range clipped to 0..1."""
    up, dn = 2.5, 1.5
    assert climb_rate(0.5, up, dn) == 0.0
    assert climb_rate(1.0, up, dn) == pytest.approx(2.5)
    assert climb_rate(0.0, up, dn) == pytest.approx(-1.5)
    assert climb_rate(0.75, up, dn) == pytest.approx(1.25)
    assert climb_rate(0.25, up, dn) == pytest.approx(-0.75)
    assert climb_rate(7.0, up, dn) == pytest.approx(2.5)
    assert climb_rate(math.nan, up, dn) == 0.0


def _att(mask: int, q: list[float], rates=(0.0, 0.0, 0.0), thrust: float = 0.5):  # noqa: ANN202
    return mav.MAVLink_set_attitude_target_message(0, 1, 1, mask, q, *rates, thrust)


def test_attitude_target_rules_as_handle_message_set_attitude_target() -> None:
    """Thrust ignored (64), |q| off 1 by more than 1e-3, some-but-not-all rates ignored: a stop
    (``mode_guided.init(true)``); all rates ignored = zero rates; the quaternion ignored = a
    body-rate target."""
    level = [1.0, 0.0, 0.0, 0.0]
    assert isinstance(decode_ardupilot(_att(64 | 7, level)), GuidedStopIn)
    assert isinstance(decode_ardupilot(_att(7, [1.002, 0, 0, 0])), GuidedStopIn)
    assert isinstance(decode_ardupilot(_att(1 | 2, level)), GuidedStopIn)
    ok = decode_ardupilot(_att(7, [1.0005, 0, 0, 0]))
    assert isinstance(ok, SetpointIn) and ok.setpoint.rates_flu_rad_s == (0.0, 0.0, 0.0)
    rates = decode_ardupilot(_att(128, level, (0.1, 0.2, 0.3), 0.7))
    assert isinstance(rates, SetpointIn)
    assert rates.setpoint.q_enu_flu is None
    assert rates.setpoint.rates_flu_rad_s == pytest.approx((0.1, -0.2, -0.3))  # FRD -> FLU
    assert rates.setpoint.thrust == pytest.approx(0.7)
    # PX4's decoder takes |q| 1.002 (it normalises within 0.1): the rule is ArduPilot's own
    assert isinstance(decode(_att(7, [1.002, 0, 0, 0])), SetpointIn)
    # actuator controls are not an ArduCopter input
    act = mav.MAVLink_set_actuator_control_target_message(0, 0, 1, 1, [0.0] * 8)
    assert decode_ardupilot(act) is None


# ------------------------------------------------------------------------------ protocol
def test_identity_heartbeat_and_autopilot_version(ap: Ap) -> None:
    """HEARTBEAT: MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_ARDUPILOTMEGA, custom_mode = STABILIZE (0),
    base_mode 81 disarmed (the shared log), BOOT (1) before "ArduPilot Ready" then STANDBY.
    AUTOPILOT_VERSION: 4.7.0 FIRMWARE_VERSION_TYPE_DEV encoded major<<24|minor<<16|patch<<8|type,
    the git hash, ArduCopter's capabilities (no SET_ACTUATOR_TARGET)."""
    hb = ap.recv("HEARTBEAT", 10.0, lambda m: m.get_srcSystem() == 1)
    assert hb is not None and hb.type == mav.MAV_TYPE_QUADROTOR
    assert hb.autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert hb.custom_mode == STABILIZE and hb.base_mode == 81
    assert ap.recv("HEARTBEAT", 10.0, lambda m: m.system_status == mav.MAV_STATE_STANDBY)
    assert ap.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == 0
    v = ap.recv("AUTOPILOT_VERSION")
    assert v is not None
    assert v.flight_sw_version == 0x04070000
    assert bytes(v.flight_custom_version) == b"bab1606c"
    caps = v.capabilities
    assert not caps & 1024  # SET_ACTUATOR_TARGET (RESERVED2 in today's common.xml)
    assert not caps & mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    for bit in (mav.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET,
                mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED,
                mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2, mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT):
        assert caps & bit


@pytest.fixture
def ap_realtime(fast_params: Path) -> Iterator[Ap]:
    """At 1 x real time: what it checks is the order messages arrive in, on the wall clock."""
    a = Ap(fast_params, speed=1.0)
    yield a
    a.close()


def test_ekf_warmup_withholds_position_and_refuses_arming(ap_realtime: Ap) -> None:
    """No GPS_GLOBAL_ORIGIN / HOME_POSITION before "EKF3 IMU0 origin set", no LOCAL_POSITION_NED
    before "EKF3 IMU0 is using GPS"; arming in GUIDED meanwhile: FAILED with "PreArm: Need
    Position Estimate" (AP_Arming_Copter::mandatory_gps_checks); afterwards "Arming motors"."""
    ap = ap_realtime
    ap.conn.mav.request_data_stream_send(1, 1, mav.MAV_DATA_STREAM_POSITION, 10, 1)
    assert ap.mode(GUIDED) == mav.MAV_RESULT_ACCEPTED  # any mode while disarmed
    assert ap.recv("HEARTBEAT", 5.0, lambda m: m.system_status == mav.MAV_STATE_STANDBY)
    refused = ap.arm()
    assert "EKF3 IMU0 is using GPS" not in ap.texts
    assert refused == mav.MAV_RESULT_FAILED
    assert ap.wait_text("PreArm: Need Position Estimate", 1.0)
    assert ap.recv("LOCAL_POSITION_NED", 15.0) is not None
    first = ap.first
    assert first["GPS_GLOBAL_ORIGIN"] >= first["EKF3 IMU0 origin set"] - 0.05
    assert first["LOCAL_POSITION_NED"] >= first["EKF3 IMU0 is using GPS"] - 0.05
    assert first["EKF3 IMU0 is using GPS"] > first["EKF3 IMU0 origin set"]
    homes = ap.count["HOME_POSITION"]
    assert ap.arm() == mav.MAV_RESULT_ACCEPTED
    assert ap.wait_text("Arming motors", 2.0)
    assert ap.count["HOME_POSITION"] == homes + 1  # home set again where it armed


def test_streams_request_data_stream_and_mavn_parameters(ap: Ap) -> None:
    """No stream before a GCS asks (MAVn_* default 0); REQUEST_DATA_STREAM EXTRA1 starts
    ATTITUDE at its rate and saves it in MAV1_EXTRA1; start_stop 0 stops it;
    SET_MESSAGE_INTERVAL sets one message (GCS_Common.cpp)."""
    assert ap.recv("ATTITUDE", 1.5) is None
    ap.conn.mav.request_data_stream_send(1, 1, mav.MAV_DATA_STREAM_EXTRA1, 10, 1)
    stamps = []
    end = time.monotonic() + 6.0
    while len(stamps) < 12 and time.monotonic() < end:
        m = ap.recv("ATTITUDE", 1.0)
        if m is not None:
            stamps.append(m.time_boot_ms)
    assert len(stamps) == 12
    period = (stamps[-1] - stamps[1]) / 10.0  # simulated ms between messages
    assert period == pytest.approx(100.0, abs=2.0)
    ap.conn.mav.param_request_read_send(1, 1, b"MAV1_EXTRA1", -1)
    pv = ap.recv("PARAM_VALUE", 3.0, lambda m: m.param_id == "MAV1_EXTRA1")
    assert pv is not None and pv.param_value == 10.0 and pv.param_type == mav.MAV_PARAM_TYPE_INT16
    ap.conn.mav.request_data_stream_send(1, 1, mav.MAV_DATA_STREAM_EXTRA1, 10, 0)
    end = time.monotonic() + 1.0
    while time.monotonic() < end:  # what was on its way
        ap.conn.recv_match(blocking=True, timeout=0.1)
    assert ap.recv("ATTITUDE", 1.5) is None
    assert ap.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_VFR_HUD, 50_000) == 0
    a, b = ap.recv("VFR_HUD", 3.0), ap.recv("VFR_HUD", 3.0)
    assert a is not None and b is not None


def test_parameters_as_arducopter_sends_them(ap: Ap) -> None:
    """PARAM_REQUEST_LIST: the firmware banner, then every parameter as a float of its
    declared type (no _HASH_CHECK, no bytewise ints: DISARM_DELAY INT8 10.0, GUID_TIMEOUT
    REAL32 3.0, the PARM defaults of the shared log); PARAM_SET GUID_OPTIONS 8 as INT32 is
    taken by value and echoed."""
    ap.conn.mav.param_request_list_send(1, 1)
    got: dict[str, object] = {}
    count = None
    end = time.monotonic() + 10.0
    while time.monotonic() < end and (count is None or len(got) < count):
        m = ap.recv("PARAM_VALUE", 1.0)
        if m is not None:
            got[m.param_id] = m
            count = m.param_count
    assert count is not None and len(got) == count
    assert "_HASH_CHECK" not in got
    assert any(t.startswith("ArduCopter V4.7.0-dev") for t in ap.texts)
    d = got["DISARM_DELAY"]
    assert d.param_type == mav.MAV_PARAM_TYPE_INT8 and d.param_value == 10.0  # type: ignore
    g = got["GUID_TIMEOUT"]
    assert g.param_type == mav.MAV_PARAM_TYPE_REAL32 and g.param_value == 3.0  # type: ignore
    for name, default in (("WPNAV_SPEED_UP", 250.0), ("WPNAV_SPEED_DN", 150.0),
                          ("LAND_SPEED", 50.0), ("RTL_ALT", 1500.0), ("GUID_OPTIONS", 0.0),
                          ("ANGLE_MAX", 3000.0), ("MAV_SYSID", 1.0)):
        assert got[name].param_value == default, name  # type: ignore[attr-defined]
    assert not any(n.startswith(("MPC_", "COM_", "SR_GCS")) for n in got)  # no PX4 names
    pv = ap.param_set("GUID_OPTIONS", 8.0, mav.MAV_PARAM_TYPE_INT32)
    assert pv is not None and pv.param_value == 8.0 and pv.param_type == mav.MAV_PARAM_TYPE_INT32


def test_modes_numbers_and_set_mode_ack(ap: Ap) -> None:
    """DO_SET_MODE custom modes (mode.h numbers) show in HEARTBEAT custom_mode; an unknown
    number is FAILED; the legacy SET_MODE is acknowledged as command 11 (MAVLINK_MSG_ID_SET_MODE,
    GCS_Common.cpp); LAND and RTL do not arm ("Arm: Mode not armable")."""
    for n in (2, 5, 6, 9, 20, 4, 0):
        assert ap.mode(n) == mav.MAV_RESULT_ACCEPTED, n
        hb = ap.recv("HEARTBEAT", 3.0, lambda m, n=n: m.custom_mode == n)
        assert hb is not None, n
    assert ap.mode(3) == mav.MAV_RESULT_FAILED  # AUTO: not simulated here
    ap.conn.mav.set_mode_send(1, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, LAND)
    ack = ap.recv("COMMAND_ACK", 3.0, lambda m: m.command == mav.MAVLINK_MSG_ID_SET_MODE)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    assert ap.wait_text("EKF3 IMU0 is using GPS", 10.0)
    assert ap.arm() == mav.MAV_RESULT_FAILED
    assert ap.wait_text("Arm: Mode not armable", 1.0)


def test_guided_targets_heartbeat_flags_and_stop_rules(ap: Ap) -> None:
    """Armed in GUIDED: base_mode 217 (position controller holding), 209 on an attitude target
    (the shared log's GUIDED flight), 217 again after a target ArduCopter refuses (thrust
    ignored, partial rates: ``mode_guided.init(true)``, hold). Targets in STABILIZE are
    ignored. NAV_TAKEOFF disarmed FAILED."""
    assert ap.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5.0) == mav.MAV_RESULT_FAILED
    pv = ap.param_set("DISARM_DELAY", 0.0, mav.MAV_PARAM_TYPE_INT8)  # no auto-disarm meanwhile
    assert pv is not None and pv.param_value == 0.0
    assert ap.wait_text("EKF3 IMU0 is using GPS", 10.0)
    assert ap.mode(GUIDED) == 0 and ap.arm() == 0

    def becomes(msg, base: int) -> bool:  # noqa: ANN001
        """Send ``msg`` at 20 Hz until a HEARTBEAT shows ``base`` (8 s at most)."""
        end = time.monotonic() + 8.0
        while time.monotonic() < end:
            ap.conn.mav.send(msg)
            if ap.recv("HEARTBEAT", 0.05, lambda m: m.base_mode == base) is not None:
                return True
        return False

    level = [1.0, 0.0, 0.0, 0.0]
    assert ap.recv("HEARTBEAT", 6.0, lambda m: m.base_mode == 217) is not None
    assert becomes(_att(7, level, thrust=0.5), 209)
    assert becomes(_att(64 | 7, level), 217)
    assert becomes(_att(7, level, thrust=0.5), 209)
    assert becomes(_att(1 | 2, level), 217)
    assert becomes(_att(7, level, thrust=0.5), 209)
    assert becomes(_att(7, [1.01, 0.0, 0.0, 0.0], thrust=0.5), 217)


@pytest.fixture
def ap_x2(fast_params: Path) -> Iterator[Ap]:
    """At 2 x real time: a target streamed on the wall clock is never 3 s of simulated time
    (GUID_TIMEOUT) late unless the client stalls for 1.5 s."""
    a = Ap(fast_params, speed=2.0)
    yield a
    a.close()


def test_guided_climb_rate_hold_timeout_land_disarm(ap_x2: Ap) -> None:
    """GUIDED on SET_ATTITUDE_TARGET with GUID_OPTIONS 0: thrust 0.5 on the ground does not take
    off, 0.8 climbs at 0.6 WPNAV_SPEED_UP = 1.5 m/s, 0.5 holds the altitude; a roll target
    leans; no target for GUID_TIMEOUT: level and hold the altitude; LAND descends at
    LAND_SPEED and disarms at touch-down ("Disarming motors")."""
    ap = ap_x2
    assert ap.wait_text("EKF3 IMU0 is using GPS", 10.0)
    assert ap.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 32, 50_000) == 0  # LOCAL_POSITION_NED
    assert ap.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 30, 50_000) == 0  # ATTITUDE
    assert ap.mode(GUIDED) == 0 and ap.arm() == 0
    state: dict[str, object] = {}

    def fly(thrust: float, seconds: float, roll: float = 0.0) -> None:
        """Send the target at ~50 Hz for ``seconds`` of simulated time (ATTITUDE stamps)."""
        q = [math.cos(roll / 2), math.sin(roll / 2), 0.0, 0.0]
        start = None
        end = time.monotonic() + 10.0 * seconds + 5.0
        while time.monotonic() < end:
            ap.conn.mav.send(_att(7, q, thrust=thrust))
            while (m := ap.conn.recv_match(blocking=False)) is not None:  # all, fresh state
                state[m.get_type()] = m
            att = state.get("ATTITUDE")
            if att is not None:
                start = att.time_boot_ms if start is None else start  # type: ignore
                if att.time_boot_ms - start >= 1000 * seconds:  # type: ignore[attr-defined]
                    return
            time.sleep(0.02)

    fly(0.5, 1.5)
    assert state["LOCAL_POSITION_NED"].z > -0.05  # type: ignore[attr-defined]
    fly(0.8, 2.5)
    vz = state["LOCAL_POSITION_NED"].vz  # type: ignore[attr-defined]
    assert -vz == pytest.approx(1.5, abs=0.3)
    fly(0.5, 2.5)
    lp = state["LOCAL_POSITION_NED"]
    assert abs(lp.vz) < 0.2 and lp.z < -2.0  # type: ignore[attr-defined]
    z_hold = lp.z  # type: ignore[attr-defined]
    fly(0.5, 1.5, roll=math.radians(10.0))
    assert math.degrees(state["ATTITUDE"].roll) == pytest.approx(10.0, abs=2.0)  # type: ignore
    t_last = state["ATTITUDE"].time_boot_ms  # type: ignore[attr-defined]
    end = time.monotonic() + 30.0  # GUID_TIMEOUT 3 s without a target, + 1.5 s (sim time)
    while time.monotonic() < end and state["ATTITUDE"].time_boot_ms < t_last + 4500:  # type: ignore
        m = ap.conn.recv_match(blocking=True, timeout=0.2)
        if m is not None:
            state[m.get_type()] = m
    assert abs(math.degrees(state["ATTITUDE"].roll)) < 2.0  # type: ignore[attr-defined]
    assert abs(state["LOCAL_POSITION_NED"].vz) < 0.3  # type: ignore[attr-defined]
    assert state["LOCAL_POSITION_NED"].z < z_hold + 1.5  # type: ignore[attr-defined]
    assert ap.command(mav.MAV_CMD_NAV_LAND) == 0
    m = ap.recv("LOCAL_POSITION_NED", 5.0, lambda m: m.vz > 0.3)
    assert m is not None
    t_land = m.time_boot_ms
    m = ap.recv("LOCAL_POSITION_NED", 10.0, lambda m: m.time_boot_ms >= t_land + 1000)
    assert m is not None and m.vz == pytest.approx(0.5, abs=0.1)  # LAND_SPEED 50 cm/s
    assert ap.wait_text("Disarming motors", 20.0)
    hb = ap.recv("HEARTBEAT", 3.0)
    assert hb is not None and not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED


def test_mavproxy_like_connect_and_param_fetch(fast_params: Path) -> None:
    """As MAVProxy: ``tcp:HOST:PORT``, wait_heartbeat, REQUEST_DATA_STREAM ALL at 4 Hz,
    ``param_fetch_all`` until every parameter is there; a second SITL on 0 takes another port;
    a UDP ``--out`` link gets the HEARTBEAT too."""
    udp = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=255)
    port = udp.port.getsockname()[1]
    a = Ap(fast_params, "--out", f"udp:127.0.0.1:{port}")
    b = Ap(fast_params)
    try:
        assert a.url != b.url
        a.conn.close()  # one client at a time (SERIAL0); the next one is taken when it goes
        c = mavutil.mavlink_connection(a.url, source_system=255)
        assert c.wait_heartbeat(timeout=10) is not None
        c.mav.request_data_stream_send(c.target_system, c.target_component,
                                       mav.MAV_DATA_STREAM_ALL, 4, 1)
        c.param_fetch_all()
        end = time.monotonic() + 10.0
        while time.monotonic() < end:
            m = c.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.5)
            if m is not None and len(c.params) >= m.param_count:
                break
        assert "GUID_TIMEOUT" in c.params and c.params["DISARM_DELAY"] == 10.0
        assert c.recv_match(type="ATTITUDE", blocking=True, timeout=5) is not None
        c.close()
        hb = udp.recv_match(type="HEARTBEAT", blocking=True, timeout=5)
        assert hb is not None and hb.autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA
    finally:
        a.close()
        b.close()
        udp.close()


def test_cli_bad_input_is_one_line() -> None:
    """A port in use (a listening TCP socket on it), three --out links, an unknown vehicle: one
    line, no traceback. The three run at once."""
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen(1)
        port = str(taken.getsockname()[1])
        outs = [x for i in range(3) for x in ("--out", f"udp:127.0.0.1:{15000 + i}")]
        runs = [(["--tcp", port], 1), (["--tcp", "0", *outs], 2),
                (["--tcp", "0", "--vehicle", "no-such-vehicle"], 2)]
        procs = [subprocess.Popen([sys.executable, "-m", "smc_sitl.cli", "--autopilot",
                                   "ardupilot", "--quiet", *extra], stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True) for extra, _ in runs]
        try:
            results = [p.communicate(timeout=60) for p in procs]
        finally:
            for p in procs:
                if p.poll() is None:
                    p.kill()
                    p.communicate()
    for (extra, code), p, (_, err) in zip(runs, procs, results, strict=True):
        assert p.returncode == code, (extra, err)
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, (extra, err)
    assert "cannot open link" in results[0][1]


def test_guided_nogps_arms_before_position_and_thrust_as_thrust(ap: Ap) -> None:
    """GUIDED_NoGPS does not need a position estimate (requires_GPS false): it arms before
    "EKF3 IMU0 is using GPS"; it ignores position targets. With GUID_OPTIONS 8 the thrust is
    throttle: 0 stays on the ground, 0.6 (above MOT_THST_HOVER 0.39) climbs."""
    assert ap.recv("HEARTBEAT", 5.0, lambda m: m.system_status == mav.MAV_STATE_STANDBY)
    pv = ap.param_set("GUID_OPTIONS", 8.0, mav.MAV_PARAM_TYPE_INT32)
    assert pv is not None and pv.param_value == 8.0
    assert ap.mode(20) == 0
    assert ap.arm() == mav.MAV_RESULT_ACCEPTED
    assert "EKF3 IMU0 is using GPS" not in ap.texts
    assert ap.wait_text("EKF3 IMU0 is using GPS", 10.0)
    assert ap.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 32, 50_000) == 0
    level = [1.0, 0.0, 0.0, 0.0]
    up = mav.MAVLink_set_position_target_local_ned_message(0, 1, 1, 1, 0b110111111000, 0, 0,
                                                          -5.0, 0, 0, 0, 0, 0, 0, 0, 0)

    def send_for(msg, seconds: float):  # noqa: ANN001, ANN202
        """Send ``msg`` once per LOCAL_POSITION_NED (20 Hz) for ``seconds`` of simulated
        time (its stamps); the last LOCAL_POSITION_NED."""
        m = ap.recv("LOCAL_POSITION_NED", 5.0)
        assert m is not None, "no LOCAL_POSITION_NED"
        t_end = m.time_boot_ms + 1000 * seconds
        while m.time_boot_ms < t_end:
            ap.conn.mav.send(msg)
            m = ap.recv("LOCAL_POSITION_NED", 5.0)
            assert m is not None, "no LOCAL_POSITION_NED"
        return m

    for msg in (up, _att(7, level, thrust=0.0)):
        last = send_for(msg, 1.5)
        assert last.z > -0.05  # neither took off
    last = send_for(_att(7, level, thrust=0.6), 2.0)
    assert last.z < -0.5 and last.vz < -0.3


def test_guided_takeoff_position_target_rtl(ap: Ap) -> None:
    """NAV_TAKEOFF in GUIDED (armed, landed): climbs at WPNAV_SPEED_UP to param7 above home and
    holds, still GUIDED (custom_mode 4) with GUIDED_ENABLED; a LOCAL_NED position target moves
    it; RTL (custom_mode 6) climbs to RTL_ALT, comes home, lands at LAND_SPEED and disarms."""
    for name, v, t in (("RTL_ALT", 400.0, mav.MAV_PARAM_TYPE_INT32),
                       ("RTL_LOIT_TIME", 0.0, mav.MAV_PARAM_TYPE_INT32),
                       ("LAND_SPEED", 150.0, mav.MAV_PARAM_TYPE_INT16)):
        pv = ap.param_set(name, v, t)
        assert pv is not None and pv.param_value == v, name
    assert ap.wait_text("EKF3 IMU0 is using GPS", 10.0)
    assert ap.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 32, 100_000) == 0
    assert ap.mode(GUIDED) == 0 and ap.arm() == 0
    assert ap.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 3.0) == 0
    m = ap.recv("LOCAL_POSITION_NED", 15.0, lambda m: m.z < -2.9)
    assert m is not None
    hb = ap.recv("HEARTBEAT", 3.0)
    assert hb is not None and hb.custom_mode == GUIDED and hb.base_mode == 217
    target = mav.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, mav.MAV_FRAME_LOCAL_NED, 0b110111111000, 3.0, 0.0, -3.0, 0, 0, 0, 0, 0, 0, 0, 0)
    ap.conn.mav.send(target)
    m = ap.recv("LOCAL_POSITION_NED", 15.0, lambda m: abs(m.x - 3.0) < 0.2 and abs(m.vx) < 0.2)
    assert m is not None and m.z == pytest.approx(-3.0, abs=0.3)
    assert ap.command(mav.MAV_CMD_NAV_RETURN_TO_LAUNCH) == 0
    m = ap.recv("LOCAL_POSITION_NED", 15.0, lambda m: m.z < -3.8)
    assert m is not None and m.x > 1.0  # climbs to RTL_ALT before it goes home
    m = ap.recv("LOCAL_POSITION_NED", 20.0, lambda m: abs(m.x) < 0.3 and m.vz > 1.0)
    assert m is not None and m.vz == pytest.approx(1.5, abs=0.3)  # LAND_SPEED
    assert ap.wait_text("Disarming motors", 20.0)


def test_alt_hold_with_the_simulated_rc_throttle_low_descends_and_disarms(ap: Ap) -> None:
    """ArduPilot SITL's RC has the throttle at its minimum (SITL_State::init): ALT_HOLD
    descends at PILOT_SPEED_DN (0: PILOT_SPEED_UP, 2.5 m/s), lands, and DISARM_DELAY later
    disarms; a disarm in flight without force is FAILED (AP_Arming_Copter::disarm)."""
    pv = ap.param_set("DISARM_DELAY", 1.0, mav.MAV_PARAM_TYPE_INT8)
    assert pv is not None and pv.param_value == 1.0
    assert ap.wait_text("EKF3 IMU0 is using GPS", 10.0)
    assert ap.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 32, 100_000) == 0
    assert ap.mode(GUIDED) == 0 and ap.arm() == 0
    assert ap.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 8.0) == 0
    assert ap.recv("LOCAL_POSITION_NED", 15.0, lambda m: m.z < -7.5) is not None
    assert ap.arm(False) == mav.MAV_RESULT_FAILED
    assert ap.mode(2) == 0
    m = ap.recv("LOCAL_POSITION_NED", 10.0, lambda m: m.vz > 2.3 and m.z < -1.5)
    assert m is not None and m.vz == pytest.approx(2.5, abs=0.2)
    assert ap.wait_text("Disarming motors", 15.0)
