"""pymavlink's ``common`` dialect as the SITL speaks it: the vehicle constants, and the two
messages ``common`` lacks, PROTOCOL_VERSION (300) and COMPONENT_METADATA (397), declared the way
pymavlink declares its own (pymavlink packs them; CRC_EXTRA from the XML definitions, 217 and
182) and registered with both v2 dialects' parsers."""

from __future__ import annotations

import struct
from typing import TypeAlias

from pymavlink.dialects.v20 import ardupilotmega as _apm2
from pymavlink.dialects.v20 import common as mav2

Message: TypeAlias = mav2.MAVLink_message

#: True when pymavlink computes CRCs with fastcrc (the fast path).
FAST_CRC = mav2.x25crc is mav2._x25crc_fast

MAV_TYPE_QUADROTOR = mav2.MAV_TYPE_QUADROTOR
MAV_AUTOPILOT_PX4 = mav2.MAV_AUTOPILOT_PX4
PARAM_TYPE_REAL32 = mav2.MAV_PARAM_TYPE_REAL32
PARAM_TYPE_INT32 = mav2.MAV_PARAM_TYPE_INT32


class MAVLinkProtocolVersionMessage(mav2.MAVLink_message):
    """PROTOCOL_VERSION (300): MAVLink versions supported (100 = 1, 200 = 2)."""

    id = 300
    msgname = "PROTOCOL_VERSION"
    fieldnames = ["version", "min_version", "max_version", "spec_version_hash",
                  "library_version_hash"]
    ordered_fieldnames = fieldnames
    fieldtypes = ["uint16_t", "uint16_t", "uint16_t", "uint8_t", "uint8_t"]
    fielddisplays_by_name: dict[str, str] = {}
    fieldenums_by_name: dict[str, str] = {}
    fieldunits_by_name: dict[str, str] = {}
    native_format = bytearray(b"<HHHBB")
    orders = [0, 1, 2, 3, 4]
    lengths = [1, 1, 1, 8, 8]
    array_lengths = [0, 0, 0, 8, 8]
    crc_extra = 217
    unpacker = struct.Struct("<HHH8B8B")
    instance_field = None
    instance_offset = -1

    def __init__(self, version: int, min_version: int, max_version: int,
                 spec_version_hash: bytes | list[int] = b"\0" * 8,
                 library_version_hash: bytes | list[int] = b"\0" * 8) -> None:
        mav2.MAVLink_message.__init__(self, self.id, self.msgname)
        self._fieldnames = self.fieldnames
        self._instance_field = self.instance_field
        self._instance_offset = self.instance_offset
        self.version, self.min_version, self.max_version = version, min_version, max_version
        self.spec_version_hash = list(bytes(spec_version_hash))
        self.library_version_hash = list(bytes(library_version_hash))

    def pack(self, mav: mav2.MAVLink, force_mavlink1: bool = False) -> bytes:
        return self._pack(mav, self.crc_extra, self.unpacker.pack(
            self.version, self.min_version, self.max_version, *self.spec_version_hash,
            *self.library_version_hash), force_mavlink1=force_mavlink1)


class MAVLinkComponentMetadataMessage(mav2.MAVLink_message):
    """COMPONENT_METADATA (397): where the component's general metadata file is."""

    id = 397
    msgname = "COMPONENT_METADATA"
    fieldnames = ["time_boot_ms", "file_crc", "uri"]
    ordered_fieldnames = fieldnames
    fieldtypes = ["uint32_t", "uint32_t", "char"]
    fielddisplays_by_name: dict[str, str] = {}
    fieldenums_by_name: dict[str, str] = {}
    fieldunits_by_name: dict[str, str] = {}
    native_format = bytearray(b"<IIc")
    orders = [0, 1, 2]
    lengths = [1, 1, 1]
    array_lengths = [0, 0, 100]
    crc_extra = 182
    unpacker = struct.Struct("<II100s")
    instance_field = None
    instance_offset = -1

    def __init__(self, time_boot_ms: int, file_crc: int, uri: bytes | str) -> None:
        mav2.MAVLink_message.__init__(self, self.id, self.msgname)
        self._fieldnames = self.fieldnames
        self._instance_field = self.instance_field
        self._instance_offset = self.instance_offset
        self.time_boot_ms, self.file_crc = time_boot_ms, file_crc
        self.uri = uri.encode() if isinstance(uri, str) else uri

    def pack(self, mav: mav2.MAVLink, force_mavlink1: bool = False) -> bytes:
        return self._pack(mav, self.crc_extra, self.unpacker.pack(
            self.time_boot_ms, self.file_crc, self.uri), force_mavlink1=force_mavlink1)


# Known to both v2 dialects a client may parse with (pymavlink's mavutil switches between them
# globally, e.g. to ardupilotmega for tlogs), so that nobody sees UNKNOWN_300.
for _cls in (MAVLinkProtocolVersionMessage, MAVLinkComponentMetadataMessage):
    for _dialect in (mav2, _apm2):
        _dialect.mavlink_map.setdefault(_cls.id, _cls)

MSG_ID_PROTOCOL_VERSION = MAVLinkProtocolVersionMessage.id
MSG_ID_COMPONENT_METADATA = MAVLinkComponentMetadataMessage.id
#: Where PX4 says its general component metadata is (the file is not there here).
COMPONENT_METADATA_URI = "mftp://etc/extras/component_general.json.xz"

MSG_ID_AUTOPILOT_VERSION = mav2.MAVLINK_MSG_ID_AUTOPILOT_VERSION
MSG_ID_HEARTBEAT = mav2.MAVLINK_MSG_ID_HEARTBEAT
MSG_ID_MISSION_CURRENT = mav2.MAVLINK_MSG_ID_MISSION_CURRENT
