"""The hot path's own MAVLink framing against pymavlink's: ``parse_datagram`` gives what
``parse_buffer`` gives (the undecoded ``Frame``s' fields decoded by pymavlink when read, the
telemetry's read from its struct: the same values, truncated payloads too), and ``smc_frame``
the bytes pymavlink packs."""

from __future__ import annotations

import math
import random
import struct
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from smc_offboard.wire import framing, link
from smc_offboard.wire.link import mavlink
from smc_offboard.wire.log_schema import SMC_FIELDS

#: decoded at once: ATTITUDE and HEARTBEAT; the others are kept as frames
DECODED = link.message_ids(("ATTITUDE", "HEARTBEAT"))


def _autopilot() -> Any:
    return mavlink.MAVLink(None, srcSystem=1, srcComponent=1)


def _frames(m: Any) -> list[bytes]:
    """One tick's worth of an autopilot's frames, several types, one all zeros."""
    msgs = [m.attitude_encode(1234, 0.1, -0.2, 0.3, 0.01, 0.02, -0.03),
            m.highres_imu_encode(5_000_000, 0.1, 0.2, -9.8, 0.0, 0.0, 0.0, 0.2, 0.0, 0.4,
                                 1013.0, 0.0, 0.0, 25.0, 0x1FFF, 0),
            m.global_position_int_encode(1234, 473_977_418, 85_455_939, 488_000, 10_000, 1,
                                         -2, 3, 9000),
            m.heartbeat_encode(2, 12, 81, 0, 4, 3),
            m.attitude_quaternion_encode(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)]
    out = []
    for msg in msgs:
        out.append(bytes(msg.pack(m)))
        m.seq = (m.seq + 1) % 256
    return out


def _same(ours: list[Any], theirs: list[Any]) -> None:
    assert [m.get_type() for m in ours] == [m.get_type() for m in theirs]
    for a, b in zip(ours, theirs, strict=True):
        assert bytes(a.get_msgbuf()) == bytes(b.get_msgbuf())
        if b.get_type() == "BAD_DATA":
            continue
        assert (a.get_seq(), a.get_srcSystem(), a.get_srcComponent(), a.get_msgId()) == (
            b.get_seq(), b.get_srcSystem(), b.get_srcComponent(), b.get_msgId())
        assert str(a) == str(b)  # a Frame's fields: pymavlink's decode, on first read


def _both(datagrams: list[bytes]) -> tuple[list[Any], list[Any]]:
    ours_mav, theirs_mav = link.packer(), link.packer()
    ours: list[Any] = []
    theirs: list[Any] = []
    for d in datagrams:
        ours += framing.parse_datagram(ours_mav, d, DECODED)
        theirs += theirs_mav.parse_buffer(d) or []
    return ours, theirs


def test_a_datagram_parses_as_pymavlink_parses_it() -> None:
    """GIVEN datagrams of whole frames WHEN cut by parse_datagram THEN the same messages as
    pymavlink's parse_buffer, the ones not decoded at once kept as frames."""
    m = _autopilot()
    datagrams = [b"".join(_frames(m)) for _ in range(3)]
    ours, theirs = _both(datagrams)
    assert len(theirs) == 15
    _same(ours, theirs)
    kinds = {m.get_type(): type(m).__name__ for m in ours}
    assert kinds == {"ATTITUDE": "AttitudeFrame", "HEARTBEAT": "MAVLink_heartbeat_message",
                     "HIGHRES_IMU": "Frame", "GLOBAL_POSITION_INT": "Frame",
                     "ATTITUDE_QUATERNION": "AttitudeQuaternionFrame"}
    imu = next(m for m in ours if m.get_type() == "HIGHRES_IMU")
    assert imu.zacc == pytest.approx(-9.8, rel=1e-6) and imu.fields_updated == 0x1FFF


def test_damaged_cut_and_foreign_bytes_go_as_pymavlink_takes_them() -> None:
    """GIVEN a frame with a wrong CRC (of a type kept undecoded), noise, a frame cut at the
    datagram's end and its rest in the next one, a MAVLink 1 frame WHEN parsed THEN the same
    messages and BAD_DATA as parse_buffer's."""
    m = _autopilot()
    f = _frames(m)
    bad_crc = f[1][:-1] + bytes(((f[1][-1] + 1) % 256,))
    v1 = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    one = bytes(v1.attitude_encode(7, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0).pack(v1,
                                                                         force_mavlink1=True))
    datagrams = [f[0] + bad_crc + f[2], b"\x01\x02" + f[3], f[0] + f[1][:9],
                 f[1][9:] + f[2], one + f[0], f[4]]
    ours, theirs = _both(datagrams)
    assert "BAD_DATA" in {m.get_type() for m in theirs}
    _same(ours, theirs)


def _frame_of(kind: Any, payload: bytes, seq: int = 7) -> bytes:
    """A MAVLink 2 frame of ``kind`` carrying ``payload`` as it is (truncated or not), with its
    CRC as the protocol defines it (X.25 over the frame after the magic, then the CRC extra)."""
    head = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, seq, 1, 1, kind.id & 0xFFFF,
                       kind.id >> 16) + payload
    crc = mavlink.x25crc(head[1:] + bytes((kind.crc_extra,))).crc
    return head + struct.pack("<H", crc)


def _same_fields(ours: Any, theirs: Any) -> None:
    """Every field of pymavlink's message, by repr (NaN, -0.0 and the type: int, float, list)."""
    assert ours.get_type() == theirs.get_type()
    for name in theirs.get_fieldnames():
        assert repr(getattr(ours, name)) == repr(getattr(theirs, name)), name


_TELEMETRY = [mavlink.mavlink_map[i] for i in sorted(link.message_ids(framing.FIELDS_DECODED))]


@settings(max_examples=200, deadline=None)
@given(kind=st.sampled_from(_TELEMETRY), data=st.data())
def test_the_telemetry_read_from_its_struct_is_what_pymavlink_decodes(kind: Any,
                                                                      data: Any) -> None:
    """GIVEN a frame of each type of FIELDS_DECODED with any payload bytes (NaN, infinities,
    extremes) cut to any length (MAVLink 2 drops trailing zeros) WHEN parsed by parse_datagram
    THEN a frame read from the struct, every field as pymavlink's parse_buffer decodes it."""
    size = kind.unpacker.size
    payload = data.draw(st.binary(min_size=1, max_size=size))
    buf = _frame_of(kind, payload)
    (ours,) = framing.parse_datagram(link.packer(), buf, ())
    (theirs,) = link.packer().parse_buffer(buf)
    assert type(ours).__name__ != "Frame" and isinstance(ours, framing.Frame)
    _same_fields(ours, theirs)


def test_any_message_without_char_fields_reads_as_pymavlink_decodes_it() -> None:
    """GIVEN every message type of the dialect without char fields (arrays of several sizes,
    extensions) and a random payload each, full and cut WHEN read by fields_frame_class's frame
    THEN every field as pymavlink decodes it; a type with char fields is refused."""
    rng = random.Random(25)
    kinds = [k for k in mavlink.mavlink_map.values() if "char" not in k.fieldtypes]
    assert len(kinds) > 150
    for kind in kinds:
        cls = framing.fields_frame_class(kind)
        size = kind.unpacker.size
        for n in (size, rng.randint(1, size)):
            buf = _frame_of(kind, rng.randbytes(n))
            _same_fields(cls(None, buf, kind.id), link.packer().decode(bytearray(buf)))
    with pytest.raises(ValueError, match="char"):
        framing.fields_frame_class(mavlink.mavlink_map[mavlink.MAVLINK_MSG_ID_STATUSTEXT])


def test_a_telemetry_frame_with_a_wrong_crc_is_bad_data() -> None:
    """GIVEN an ATTITUDE frame whose CRC is off by one WHEN parsed THEN BAD_DATA, as
    parse_buffer gives, and nothing read from its struct."""
    kind = mavlink.mavlink_map[mavlink.MAVLINK_MSG_ID_ATTITUDE]
    buf = bytearray(_frame_of(kind, bytes(range(1, 29))))
    buf[-1] ^= 1
    (ours,) = framing.parse_datagram(link.packer(), bytes(buf), ())
    (theirs,) = link.packer().parse_buffer(bytes(buf))
    assert ours.get_type() == theirs.get_type() == "BAD_DATA"


@pytest.mark.parametrize("values", [[0.0] * len(SMC_FIELDS),
                                    [math.pi * (k + 1) for k in range(len(SMC_FIELDS))],
                                    [1.5] * (len(SMC_FIELDS) - 3) + [0.0] * 3])
def test_the_log_row_frame_is_pymavlinks(values: list[float]) -> None:
    """GIVEN the values of a log row WHEN framed by smc_frame THEN the bytes pymavlink packs
    for smc_array (trailing zeros cut), at the same sequence numbers through the wrap."""
    ours_mav, theirs_mav = link.packer(), link.packer()
    ours_mav.seq = theirs_mav.seq = 254
    for k in range(3):
        ours = link.smc_frame(ours_mav, 1_000_000 + k, values)
        theirs = link.pack(theirs_mav, link.smc_array(1_000_000 + k, values)).get_msgbuf()
        assert ours == bytes(theirs)
        assert ours_mav.seq == theirs_mav.seq
    assert ours_mav.seq == 1


class _Wire:
    """What ``link.send`` writes to: the connection's ``mav`` and its file."""

    def __init__(self) -> None:
        self.mav = mavlink.MAVLink(self, srcSystem=1, srcComponent=191)
        self.written: list[bytes] = []

    def write(self, buf: bytes) -> None:
        self.written.append(bytes(buf))


@pytest.mark.parametrize("signed", [False, True])
def test_a_setpoint_goes_out_as_pymavlink_sends_it(signed: bool) -> None:
    """GIVEN SET_ATTITUDE_TARGETs (rates, attitude, an all-zero one) and a HEARTBEAT WHEN sent
    by link.send THEN the bytes pymavlink's own send writes, sequence numbers through the wrap,
    signed too when signing is on."""
    ours, theirs = _Wire(), _Wire()
    for w in (ours, theirs):
        w.mav.seq = 254
        if signed:
            w.mav.signing.secret_key = link.signing_key("k")
            w.mav.signing.sign_outgoing = True
            w.mav.signing.timestamp = 1000

    def messages() -> list[Any]:
        return [link.attitude_target(4321, (1, 1), 128, (1.0, 0.0, 0.0, 0.0), (0.5, -0.25, 2.0),
                                     0.6),
                link.attitude_target(2**33 + 5, (1, 1), 7, (0.9, 0.1, -0.2, 0.3),
                                     (0.0, 0.0, 0.0), 0.0),
                link.attitude_target(0, (0, 0), 0, (0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0),
                link.heartbeat_onboard()]

    returned = [link.send(ours, msg) for msg in messages()]
    for msg in messages():
        theirs.mav.send(msg)
    assert ours.written == theirs.written == returned
    assert ours.mav.seq == theirs.mav.seq == 2
    assert ours.mav.total_bytes_sent == theirs.mav.total_bytes_sent
