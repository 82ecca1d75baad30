"""MAVLink 2 framing on the control step's path, beside pymavlink (the encoder of everything
else and the decoder of all but the telemetry): :func:`parse_datagram` cuts a datagram into
whole frames; the telemetry of :data:`FIELDS_DECODED` it reads with the message's own struct
and pymavlink's layout of its fields (:class:`Frame` subclasses, 1-2 us instead of
``decode``'s 6-13), hands pymavlink's ``decode`` the others whose fields are read at once, and
keeps the rest as :class:`Frame` (decoded by pymavlink when first read); :class:`FramePacker`
frames one message type from a cached struct, byte for byte as pymavlink packs it."""

from __future__ import annotations

import struct
from collections.abc import Callable, Container
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

Message = Any  # a pymavlink MAVLink_message
MAVLink = Any  # a pymavlink MAVLink encoder/decoder

_V2_MAGIC = mavlink.PROTOCOL_MARKER_V2
_V2_FRAMING = mavlink.HEADER_LEN_V2 + 2  # the header and the CRC
_SIGNED = mavlink.MAVLINK_IFLAG_SIGNED
_SIGNATURE_LEN = mavlink.MAVLINK_SIGNATURE_BLOCK_LEN


class Frame:
    """A received MAVLink 2 message whose CRC was checked and whose fields are decoded by
    pymavlink (``MAVLink.decode``) only when first read: the header's getters and the wire
    bytes (``get_msgbuf``) without decoding, for the messages the offboard only counts and
    logs."""

    __slots__ = ("_buf", "_mav", "_msg", "_type", "_msgid", "_seq", "_src")

    def __init__(self, mav: MAVLink, buf: bytes, msgid: int) -> None:
        self._buf, self._mav, self._msg, self._msgid = buf, mav, None, msgid
        # the map read now, not at import: smc_sitl adds classes to it (PROTOCOL_VERSION)
        self._type = mavlink.mavlink_map[msgid].msgname
        self._seq, self._src = buf[4], (buf[5], buf[6])

    def get_type(self) -> str:
        return self._type

    def get_msgId(self) -> int:  # noqa: N802 (pymavlink's name)
        return self._msgid

    def get_seq(self) -> int:
        return self._seq

    def get_srcSystem(self) -> int:  # noqa: N802
        return self._src[0]

    def get_srcComponent(self) -> int:  # noqa: N802
        return self._src[1]

    def get_msgbuf(self) -> bytes:
        return self._buf

    def decoded(self) -> Message:
        """pymavlink's message (decoded on the first call)."""
        if self._msg is None:
            self._msg = self._mav.decode(bytearray(self._buf))
        return self._msg

    def __getattr__(self, name: str) -> Any:
        return getattr(self.decoded(), name)

    def __str__(self) -> str:
        return str(self.decoded())


#: The telemetry read on every control step (and the simulator's truth), decoded by
#: :func:`fields_frame_class`'s frames: the fields pymavlink's ``decode`` gives, from its own
#: layout of each message (``tests/offboard/test_wire_frames.py`` compares them).
FIELDS_DECODED = ("ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED",
                  "HIL_STATE_QUATERNION")


def _field(i: int) -> property:
    return property(lambda f: f._t[i])


def _array(i: int, n: int) -> property:
    return property(lambda f: list(f._t[i:i + n]))


def fields_frame_class(kind: Any) -> type[Frame]:
    """A :class:`Frame` of the message type ``kind`` whose fields are read from its payload
    as pymavlink's ``decode`` reads them: the payload zero-extended to the struct's size
    (MAVLink 2 truncation), unpacked in wire order, each field taken by pymavlink's ``orders``
    and ``lengths`` (an array as a list); only for types without char fields (text stays
    pymavlink's to decode)."""
    if any(t == "char" for t in kind.fieldtypes):
        raise ValueError(f"{kind.msgname}: char fields are pymavlink's to decode")
    unpacker, size = kind.unpacker, kind.unpacker.size
    fields: dict[str, Any] = {"__slots__": ("_t",)}
    for i, name in enumerate(kind.fieldnames):
        order = kind.orders[i]
        n, tip = kind.lengths[order], sum(kind.lengths[:order])
        fields[name] = _field(tip) if n == 1 else _array(tip, n)

    def __init__(self: Any, mav: MAVLink, buf: bytes, msgid: int) -> None:  # noqa: N807
        Frame.__init__(self, mav, buf, msgid)
        end = len(buf) - (_SIGNATURE_LEN if buf[2] & _SIGNED else 0) - 2
        payload = buf[mavlink.HEADER_LEN_V2:end]
        self._t = unpacker.unpack(payload.ljust(size, b"\0") if len(payload) < size
                                  else payload[:size])
    fields["__init__"] = __init__
    return type(f"{kind.msgname.title().replace('_', '')}Frame", (Frame,), fields)


#: The frame class of each message id of :data:`FIELDS_DECODED`.
_FIELDS_FRAMES: dict[int, Callable[[MAVLink, bytes, int], Frame]] = {
    kind.id: fields_frame_class(kind) for kind in mavlink.mavlink_map.values()
    if kind.msgname in FIELDS_DECODED}


def _decode(mav: MAVLink, buf: bytearray) -> Message:
    """One whole frame through pymavlink's ``decode``; an invalid one as ``BAD_DATA`` (its
    ``robust_parsing``, as ``parse_buffer`` does)."""
    try:
        return mav.decode(buf)
    except mavlink.MAVError as exc:
        if not mav.robust_parsing:
            raise
        mav.total_receive_errors += 1
        return mavlink.MAVLink_bad_data(buf, exc.message)


def parse_datagram(mav: MAVLink, data: bytes, decoded: Container[int] | None = None) -> list[
        Message]:
    """The messages of one datagram, in order: its whole MAVLink 2 frames cut at their
    lengths and, once the CRC is right (a wrong one: ``decode``'s ``BAD_DATA``), the telemetry
    of :data:`FIELDS_DECODED` read from its struct, the others given to pymavlink's ``decode``
    when the id is in ``decoded``, else kept as a :class:`Frame` (``decoded`` None: every one
    through ``decode``). Anything else (a parser holding a partial frame, signing, MAVLink 1, an
    unknown incompatibility flag, a cut frame, noise) goes from there to ``parse_buffer``."""
    if mav.buf_len() or mav.signing.secret_key is not None:
        return mav.parse_buffer(data) or []
    out: list[Message] = []
    i, n, known = 0, len(data), mavlink.mavlink_map
    while i + _V2_FRAMING <= n and data[i] == _V2_MAGIC:
        flags = data[i + 2]
        if flags & ~_SIGNED:
            break
        end = i + _V2_FRAMING + data[i + 1] + (_SIGNATURE_LEN if flags & _SIGNED else 0)
        if end > n:
            break
        msgid = data[i + 7] | data[i + 8] << 8 | data[i + 9] << 16
        buf = data[i:end]
        kind = known.get(msgid)
        fast = _FIELDS_FRAMES.get(msgid)
        if (decoded is None or (fast is None and msgid in decoded) or kind is None
                or not _crc_ok(buf, kind.crc_extra, flags)):
            out.append(_decode(mav, bytearray(buf)))
        else:
            out.append((fast or Frame)(mav, buf, msgid))
        i = end
    if i < n:
        out.extend(mav.parse_buffer(data[i:]) or ())
    return out


#: pymavlink's CRC function (fastcrc's CRC-16/MCRF4XX) when it has it, else None
_MCRF4XX: Callable[[bytes, int], int] | None = getattr(mavlink, "mcrf4xx", None)


def _crc_ok(buf: bytes, crc_extra: int, flags: int) -> bool:
    """A whole MAVLink 2 frame's CRC (over the bytes after the magic and the message's CRC
    extra) is right."""
    end = len(buf) - (_SIGNATURE_LEN if flags & _SIGNED else 0) - 2
    data = buf[1:end] + bytes((crc_extra,))
    crc = mavlink.x25crc(data).crc if _MCRF4XX is None else _MCRF4XX(data, 0xFFFF)
    return bool(crc == buf[end] | buf[end + 1] << 8)


class FramePacker:
    """Unsigned MAVLink 2 frames of one message type from its payload's fields in wire order
    (its pymavlink ``unpacker``'s), byte for byte as pymavlink's ``pack`` makes them: the
    payload's trailing zero bytes cut (one kept), the CRC over the frame after the magic and
    the type's CRC extra; no message object."""

    _HEADER = struct.Struct("<BBBBBBBHB")
    _CRC = struct.Struct("<H")

    def __init__(self, kind: Any) -> None:
        self._payload, self._id = kind.unpacker, kind.id
        self._extra = bytes((kind.crc_extra,))

    def frame(self, m: MAVLink, *fields: Any) -> bytes:
        """The frame with ``m``'s identity and sequence number (the caller advances it)."""
        payload = self._payload.pack(*fields).rstrip(b"\0") or b"\0"
        body = self._HEADER.pack(_V2_MAGIC, len(payload), 0, 0, m.seq, m.srcSystem,
                                 m.srcComponent, self._id & 0xFFFF, self._id >> 16) + payload
        data = body[1:] + self._extra
        crc = mavlink.x25crc(data).crc if _MCRF4XX is None else _MCRF4XX(data, 0xFFFF)
        return body + self._CRC.pack(crc)

__all__ = ["FIELDS_DECODED", "Frame", "FramePacker", "fields_frame_class", "parse_datagram"]
