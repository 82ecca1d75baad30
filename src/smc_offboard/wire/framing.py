"""MAVLink 2 framing on the control step's path, beside pymavlink (which stays the parser of
every field read and the encoder of everything else): :func:`parse_datagram` cuts a datagram
into whole frames and hands pymavlink's ``decode`` only those whose fields are read at once,
the rest kept as :class:`Frame` (decoded by pymavlink when first read); :class:`FramePacker`
frames one message type from a cached struct, byte for byte as pymavlink packs it."""

from __future__ import annotations

import struct
from collections.abc import Container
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
    lengths and each given to pymavlink's ``decode`` when its id is in ``decoded`` (None:
    all), else kept as a :class:`Frame` once its CRC is right (a wrong one: ``decode``'s
    ``BAD_DATA``). Anything else (a parser holding a partial frame, signing, MAVLink 1, an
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
        if (decoded is None or msgid in decoded or kind is None
                or not _crc_ok(buf, kind.crc_extra, flags)):
            out.append(_decode(mav, bytearray(buf)))
        else:
            out.append(Frame(mav, buf, msgid))
        i = end
    if i < n:
        out.extend(mav.parse_buffer(data[i:]) or ())
    return out


def _crc_ok(buf: bytes, crc_extra: int, flags: int) -> bool:
    """A whole MAVLink 2 frame's CRC (over the bytes after the magic and the message's CRC
    extra) is right."""
    end = len(buf) - (_SIGNATURE_LEN if flags & _SIGNED else 0) - 2
    return bool(mavlink.x25crc(buf[1:end] + bytes((crc_extra,))).crc
                == buf[end] | buf[end + 1] << 8)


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
        return body + self._CRC.pack(mavlink.x25crc(body[1:] + self._extra).crc)

__all__ = ["Frame", "FramePacker", "parse_datagram"]
