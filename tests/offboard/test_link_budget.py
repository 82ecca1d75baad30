"""The serial link budget (issue 24 item 5): MAVLink 2 frame sizes and the bytes per second a
flight needs each way, against sizes computed by hand from the MAVLink XML (common.xml as
pymavlink 2.4.50 ships it: field types summed, extensions included), not from the code."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from smc_offboard.offboard.port import MavlinkPort
from smc_offboard.offboard.preflight_checks import link_budget_verdict
from smc_offboard.wire import link_budget as lb

#: Payload bytes from the XML's fields (uint8 1, uint16/int16 2, uint32/int32/float 4,
#: uint64/int64 8, arrays times their length).
PAYLOAD = {
    # time_boot_ms u32; roll pitch yaw rollspeed pitchspeed yawspeed float
    "ATTITUDE": 4 + 6 * 4,
    # time_boot_ms u32; x y z vx vy vz float
    "LOCAL_POSITION_NED": 4 + 6 * 4,
    # time_usec u64; attitude_quaternion float[4]; rollspeed pitchspeed yawspeed float; lat lon
    # alt i32; vx vy vz i16; ind_airspeed true_airspeed u16; xacc yacc zacc i16
    "HIL_STATE_QUATERNION": 8 + 16 + 12 + 12 + 6 + 4 + 6,
    # time_usec u64; group_mlx target_system target_component u8; controls float[8]
    "SET_ACTUATOR_CONTROL_TARGET": 8 + 3 + 32,
    # time_boot_ms u32; target_system target_component type_mask u8; q float[4];
    # body_roll_rate body_pitch_rate body_yaw_rate thrust float
    "SET_ATTITUDE_TARGET": 4 + 3 + 16 + 16,
    # time_boot_ms u32; target_system target_component coordinate_frame u8; type_mask u16;
    # x y z vx vy vz afx afy afz yaw yaw_rate float
    "SET_POSITION_TARGET_LOCAL_NED": 4 + 3 + 2 + 11 * 4,
    # type autopilot base_mode u8; custom_mode u32; system_status mavlink_version u8
    "HEARTBEAT": 3 + 4 + 2,
    # vtol_state landed_state u8
    "EXTENDED_SYS_STATE": 2,
    # tc1 ts1 i64
    "TIMESYNC": 16,
}
HEADER, CRC, SIGNATURE = 10, 2, 13


@pytest.mark.parametrize("name", sorted(PAYLOAD))
def test_frame_sizes_are_header_payload_crc_and_signature(name):
    assert lb.frame_bytes(name) == HEADER + PAYLOAD[name] + CRC
    assert lb.frame_bytes(name, signed=True) == HEADER + PAYLOAD[name] + CRC + SIGNATURE


def _frame(name: str, signed: bool = False) -> int:
    return HEADER + PAYLOAD[name] + CRC + (SIGNATURE if signed else 0)


def test_250_hz_actuator_does_not_fit_57600_baud_and_17_hz_does():
    """By hand: down 40 + 40 + 76 = 156 B a step, plus HEARTBEAT 21 B/s and EXTENDED_SYS_STATE
    14 B x 5 Hz; up 55 B a step plus our HEARTBEAT; half of 5,760 B/s = 2,880 B/s is planned:
    (2880 - 91) / 156 = 17.9 Hz."""
    need = lb.link_need("actuator", signed=False)
    down_step = sum(_frame(n) for n in ("ATTITUDE", "LOCAL_POSITION_NED",
                                        "HIL_STATE_QUATERNION"))
    assert down_step == 156
    assert need.down.at(250.0) == pytest.approx(156 * 250 + 21 + 14 * 5)
    assert need.up.at(250.0) == pytest.approx(55 * 250 + 21)
    assert not need.fits(250.0, 57600)
    assert lb.fitting_rate(need, 57600) == 17
    assert need.fits(17.0, 57600) and not need.fits(18.0, 57600)
    assert need.fits(250.0, 921600)
    # the upstream alone would carry (2880 - 21) / 55 = 52 Hz
    assert need.up.max_rate(2880.0) == pytest.approx((2880 - 21) / 55)


def test_signing_adds_13_bytes_to_every_frame():
    signed = lb.link_need("position", signed=True)
    assert signed.up.per_step == _frame("SET_POSITION_TARGET_LOCAL_NED", True) == 78
    assert signed.down.per_step == 156 + 3 * SIGNATURE
    assert signed.down.fixed == _frame("HEARTBEAT", True) + 5 * _frame("EXTENDED_SYS_STATE", True)
    # (46080 - (34 + 27 * 5)) / 195 = 235.4
    assert lb.fitting_rate(signed, 921600) == 235


@pytest.mark.parametrize(("baud", "rate"), [(57600, 17), (115200, 36), (921600, 294)])
def test_fitting_rates_by_baud(baud, rate):
    """(baud / 10 / 2 - 91) / 156, rounded down."""
    assert lb.fitting_rate(lb.link_need("actuator", False), baud) == rate


def test_the_verdict_refuses_naming_the_need_the_link_and_a_rate_that_fits():
    v = link_budget_verdict("/dev/ttyUSB0", 57600, 250.0, "actuator", False)
    assert v.refused
    assert "/dev/ttyUSB0 at 57600 baud carries 5760 B/s each way" in v.text
    assert "(the flight plans on 50%: 2880 B/s)" in v.text
    assert "needs 13771 B/s up" in v.text and "39091 B/s down" in v.text
    assert v.text.endswith("--rate 17 or lower fits")
    ok = link_budget_verdict("/dev/ttyUSB0", 921600, 250.0, "actuator", False)
    assert not ok.refused and "92160 B/s" in ok.text
    none = link_budget_verdict("/dev/ttyS0", 1200, 50.0, "rates", False)
    assert none.refused and "no control rate fits" in none.text


def test_the_port_knows_a_serial_baud_and_signing():
    serial = SimpleNamespace(baud="921600", mav=SimpleNamespace(
        signing=SimpleNamespace(sign_outgoing=True)))
    port = MavlinkPort(serial, None, "/dev/ttyACM0,921600")
    assert port.serial_baud == 921600 and port.signed
    udp = SimpleNamespace(mav=SimpleNamespace(signing=SimpleNamespace(sign_outgoing=False)))
    port = MavlinkPort(udp, None, "udpin:0.0.0.0:14540")
    assert port.serial_baud is None and not port.signed
    # a radio behind a UDP bridge
    assert MavlinkPort(udp, None, "udpin:0.0.0.0:14540", link_baud=57600).serial_baud == 57600
