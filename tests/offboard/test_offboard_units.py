"""The offboard process's pure parts: command queue, telemetry tracker, output encodings."""

from __future__ import annotations

import math

import pytest

from smc_offboard.autopilots.normalisation import FullScale
from smc_offboard.core import frames
from smc_offboard.core.types import Command, ControlStatus
from smc_offboard.offboard.commands import CommandQueue, CommandRefused
from smc_offboard.offboard.flight import _measured_dt
from smc_offboard.offboard.outputs import (
    IGNORE_ATTITUDE,
    IGNORE_BODY_RATES,
    make_setpoint,
)
from smc_offboard.offboard.telemetry import LinkStats, TelemetryTracker
from smc_offboard.wire import link


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def _queue():
    sent: list = []
    clock = FakeClock()
    q = CommandQueue(sent.append, clock)
    return q, sent, clock


# ------------------------------------------------------------------------------- commands
def test_commands_leave_in_order_one_at_a_time():
    """GIVEN two queued commands WHEN polled THEN only the first goes out until it is ACKed."""
    q, sent, _ = _queue()
    q.submit(link.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,))
    q.submit(link.MAV_CMD_DO_SET_MODE, (1.0, 6.0))
    assert sent == []  # nothing leaves before poll (after the step's setpoint)
    q.poll()
    q.poll()
    assert [m.command for m in sent] == [link.MAV_CMD_COMPONENT_ARM_DISARM]
    assert q.on_ack(link.MAV_CMD_COMPONENT_ARM_DISARM, link.MAV_RESULT_ACCEPTED) == (1.0,)
    q.poll()
    assert [m.command for m in sent][-1] == link.MAV_CMD_DO_SET_MODE
    assert sent[-1].param2 == 6.0


def test_command_retried_with_confirmation_then_given_up():
    """MAVSDK-like: resent after 0.5 s with confirmation 1, 2, 3; then a clear error."""
    q, sent, clock = _queue()
    q.submit(link.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,))
    q.poll()
    for _ in range(3):
        clock.t += 0.51
        q.poll()
    assert [m.confirmation for m in sent] == [0, 1, 2, 3]
    clock.t += 0.51
    with pytest.raises(CommandRefused, match="MAV_CMD_COMPONENT_ARM_DISARM: no COMMAND_ACK"):
        q.poll()


def test_refusal_names_the_mav_result():
    q, _, _ = _queue()
    q.submit(link.MAV_CMD_DO_SET_MODE, (1.0, 6.0))
    q.poll()
    with pytest.raises(CommandRefused, match="TEMPORARILY_REJECTED"):
        q.on_ack(link.MAV_CMD_DO_SET_MODE, 1)  # MAV_RESULT_TEMPORARILY_REJECTED


def test_optional_refusal_is_only_a_warning_and_in_progress_extends():
    q, sent, clock = _queue()
    q.submit(link.MAV_CMD_SET_MESSAGE_INTERVAL, (30.0, 4000.0), optional=True)
    q.poll()
    clock.t += 0.4
    q.on_ack(link.MAV_CMD_SET_MESSAGE_INTERVAL, link.MAV_RESULT_IN_PROGRESS)
    clock.t += 0.4  # 0.8 s after sending, 0.4 s after IN_PROGRESS: no resend yet
    q.poll()
    assert len(sent) == 1
    q.on_ack(link.MAV_CMD_SET_MESSAGE_INTERVAL, 3)  # UNSUPPORTED
    assert not q.busy()
    assert "UNSUPPORTED" in q.warnings[0]


def test_ack_for_another_command_is_ignored():
    q, _, _ = _queue()
    q.submit(link.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,))
    q.poll()
    assert q.on_ack(link.MAV_CMD_DO_SET_MODE, link.MAV_RESULT_ACCEPTED) is None
    assert q.busy()


# ------------------------------------------------------------------------------ telemetry
def test_step_due_only_when_attitude_and_position_are_both_new():
    tr = TelemetryTracker(stale_after_s=0.5)
    tr.attitude(1.000, (0.1, 0.0, 0.0), (0.0, 0.0, 0.0), 10.0)
    assert not tr.ready()
    tr.position(1.000, (1.0, 2.0, 3.0), (0.0, 0.0, 0.0), 10.0)
    assert tr.ready()
    s = tr.take()
    assert (s.t_s, s.pos_enu_m, s.euler_rad[0]) == (1.0, (1.0, 2.0, 3.0), 0.1)
    assert not tr.ready()
    tr.attitude(1.004, (0.1, 0.0, 0.0), (0.0, 0.0, 0.0), 10.004)
    assert not tr.ready()  # position not updated yet


def test_out_of_order_telemetry_rejected_and_staleness_reported():
    tr = TelemetryTracker(stale_after_s=0.5)
    tr.attitude(2.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 1.0)
    tr.position(2.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 1.0)
    tr.attitude(1.5, (9.0, 0.0, 0.0), (0.0, 0.0, 0.0), 1.1)  # older than what we have
    assert tr.stats.rejected == 1
    assert tr.take().euler_rad[0] == 0.0
    assert tr.stale(1.4) is None
    assert "telemetry for 0.60 s" in tr.stale(1.6)


def test_sequence_gaps_count_as_lost():
    st = LinkStats()
    for seq in (250, 251, 254, 255, 1):  # 252, 253 and 0 missing (wrap at 256)
        st.count("ATTITUDE")
        st.sequence(seq)
    assert st.lost == 3
    assert st.loss_fraction == pytest.approx(3 / 8)


def test_measured_dt_snaps_to_nominal_and_clamps():
    assert _measured_dt(0.004001, 0.004) == 0.004
    assert _measured_dt(0.0061, 0.004) == pytest.approx(0.0061)
    assert _measured_dt(0.1, 0.004) == 0.008
    assert _measured_dt(0.0005, 0.004) == 0.002


# -------------------------------------------------------------------------------- outputs
def _status(att=(0.1, -0.2, 0.3), rates=(0.01, 0.02, -0.03)) -> ControlStatus:
    z4 = (0.0, 0.0, 0.0, 0.0)
    return ControlStatus(z4, z4, z4, z4, z4, att, rates)


def test_actuator_output_normalises_and_flags_clipping(vehicle):
    fs = FullScale.of(vehicle)
    sp = make_setpoint("actuator", Command(0.5 * fs.thrust_n, (0.1 * fs.torque_xy_nm,
                                                               0.2 * fs.torque_xy_nm,
                                                               0.3 * fs.torque_z_nm)),
                       _status(), fs)
    # FLU -> FRD: pitch and yaw change sign
    assert sp.controls == pytest.approx((0.1, -0.2, -0.3, 0.5))
    assert not sp.clipped
    sp = make_setpoint("actuator", Command(-100.0, (0.0, 0.0, 0.0)), _status(), fs)
    assert sp.controls[3] == 0.0 and sp.clipped


def test_rates_output_is_frd_body_rates_with_attitude_ignored(vehicle):
    fs = FullScale.of(vehicle)
    sp = make_setpoint("rates", Command(0.25 * fs.thrust_n, (0.0, 0.0, 0.0)), _status(), fs)
    assert sp.type_mask == IGNORE_ATTITUDE
    assert sp.body_rates_frd_rad_s == pytest.approx((0.01, -0.02, 0.03))
    assert sp.thrust == pytest.approx(0.25)


def test_attitude_output_quaternion_is_the_reference_in_ned_frd(vehicle):
    """GIVEN references (phi, theta, psi) in ENU/FLU THEN q is NED->FRD with roll kept, pitch
    negated and yaw_ned = pi/2 - yaw_enu."""
    fs = FullScale.of(vehicle)
    sp = make_setpoint("attitude", Command(fs.thrust_n, (0.0, 0.0, 0.0)), _status(), fs)
    assert sp.type_mask == IGNORE_BODY_RATES
    roll, pitch, yaw = frames.euler_from_quat(sp.q_ned_frd)
    assert (roll, pitch, yaw) == pytest.approx((0.1, 0.2, math.pi / 2 - 0.3))
    assert sp.thrust == 1.0


def test_unknown_output_mode_is_an_error(vehicle):
    with pytest.raises(ValueError, match="unknown output mode"):
        make_setpoint("servo", Command(1.0, (0.0, 0.0, 0.0)), _status(), FullScale.of(vehicle))


@pytest.mark.parametrize(("url", "expected"), [
    ("/dev/ttyACM0,921600", ("/dev/ttyACM0", 921600)),
    ("/dev/ttyUSB0", ("/dev/ttyUSB0", 57600)),
    ("udpin:0.0.0.0:14540", ("udpin:0.0.0.0:14540", 57600)),
    ("tcp:127.0.0.1:5760", ("tcp:127.0.0.1:5760", 57600)),
])
def test_serial_device_takes_a_mavproxy_style_baud_rate(url, expected):
    assert link.serial_device(url) == expected


@pytest.mark.loopback
def test_receive_returns_every_frame_of_a_datagram_and_replies_reach_the_peer():
    """A PX4-like peer packs one step's frames into one datagram: all of them come back in
    order from one call, and what the listener sends then goes to that peer."""
    import socket

    from pymavlink.dialects.v20 import ardupilotmega as mav

    conn = link.connect("udpin:127.0.0.1:0")
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.bind(("127.0.0.1", 0))
    peer.settimeout(2.0)
    enc = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    frames = b"".join(bytes(m.pack(enc)) for m in (
        mav.MAVLink_attitude_message(10, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0),
        mav.MAVLink_local_position_ned_message(10, 1.0, 2.0, -3.0, 0.0, 0.0, 0.0),
        mav.MAVLink_heartbeat_message(2, 12, 1, 0, 3, 3)))
    try:
        peer.sendto(frames + b"\xff\x00garbage", ("127.0.0.1", link.local_port(conn)))
        got = link.receive(conn, 2.0)
        assert [m.get_type() for m in got[:3]] == ["ATTITUDE", "LOCAL_POSITION_NED",
                                                   "HEARTBEAT"]
        assert got[1].z == pytest.approx(-3.0)
        conn.mav.send(link.heartbeat_onboard())
        data, _ = peer.recvfrom(1024)
        assert data[0] == 0xFD  # a MAVLink 2 frame came back to the peer
        assert all(m.get_type() == "BAD_DATA" for m in got[3:])  # the trailing garbage
        assert link.receive(conn, 0.05) == []
    finally:
        peer.close()
        conn.close()


def test_in_lockstep_a_slow_simulator_is_not_lost_telemetry(vehicle, gains, position_loop):
    """GIVEN lockstep (the simulator's clock waits for our setpoints) THEN the flight counts
    telemetry as lost only after LOCKSTEP_TELEMETRY_TIMEOUT_S of wall time, not the real-time
    1 s: a starved peer on a loaded machine must not abort a flight that is not moving."""
    import dataclasses

    from smc_offboard.core import params
    from smc_offboard.offboard.config import FlightConfig
    from smc_offboard.offboard.flight import OffboardFlight
    from smc_offboard.offboard.session import LOCKSTEP_TELEMETRY_TIMEOUT_S

    class _NoPort:
        tlog = None
        address = "none"

        def send(self, msg) -> None:
            pass

    cfg = FlightConfig(params.load_scenario("s1"), "sosmc")
    flights = [OffboardFlight(c, _NoPort(), vehicle, gains["sosmc"], position_loop)  # type: ignore[arg-type]
               for c in (cfg, dataclasses.replace(cfg, lockstep=True))]
    assert LOCKSTEP_TELEMETRY_TIMEOUT_S >= 5.0
    for f in flights:
        f.tracker.attitude(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 100.0)
        f.tracker.position(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 100.0)
    realtime, lockstep = (f.tracker for f in flights)
    assert realtime.stale(102.0) is not None and lockstep.stale(102.0) is None
    assert lockstep.stale(100.0 + LOCKSTEP_TELEMETRY_TIMEOUT_S + 0.1) is not None


def test_in_lockstep_the_first_setpoint_waits_for_a_slow_first_answer(vehicle, gains,
                                                                     position_loop):
    """GIVEN lockstep and no telemetry yet (the simulator's first step, slow on a loaded
    machine) THEN the first setpoint goes once and again only after LOCKSTEP_FIRST_ANSWER_S,
    not 0.1 s later (a second one would step the clock once more than the flight asked for:
    the same flight gave other figures beside two busy loops); once the simulator has
    answered, or in real time, the last setpoint goes again after 0.1 s without an answer."""
    import dataclasses

    from smc_offboard.core import params
    from smc_offboard.offboard.config import FlightConfig
    from smc_offboard.offboard.flight import LOCKSTEP_FIRST_ANSWER_S, OffboardFlight

    class _Port:
        tlog = None
        address = "none"

        def __init__(self) -> None:
            self.sent: list[object] = []

        def send(self, msg) -> None:
            self.sent.append(msg)

    cfg = FlightConfig(params.load_scenario("s1"), "sosmc")
    assert LOCKSTEP_FIRST_ANSWER_S >= 1.0
    sent = {}
    for lockstep in (False, True):
        port = _Port()
        f = OffboardFlight(dataclasses.replace(cfg, lockstep=lockstep), port, vehicle,  # type: ignore[arg-type]
                           gains["sosmc"], position_loop)
        f.last_setpoint, f.phase = "neutral", "prestream"
        for now in (100.0, 100.05, 100.5):
            f._decide(now)
        sent[lockstep] = len(port.sent)
        if lockstep:
            f._decide(100.0 + LOCKSTEP_FIRST_ANSWER_S + 0.1)
            assert len(port.sent) == 2
            f.tracker.attitude(0.004, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 102.2)
            f.tracker.take_attitude_tick()
            f._decide(102.25)
            f._decide(102.35)
            assert len(port.sent) == 3  # answered: 0.1 s again
    assert sent == {False: 2, True: 1}
