"""Outbound replies and events: the ``encode_*`` functions turn a reply (an ack, a parameter,
a mission-protocol answer, a status text, ...) into a message object for a link to send."""

from __future__ import annotations

from smc_sitl.mavlink_dialect import (
    COMPONENT_METADATA_URI,
    MAV_AUTOPILOT_PX4,
    MAV_TYPE_QUADROTOR,
    MAVLinkComponentMetadataMessage,
    MAVLinkProtocolVersionMessage,
    Message,
    mav2,
)
from smc_sitl.mavlink_params import param_to_wire
from smc_sitl.mission import Reply


def encode_heartbeat(base_mode: int, custom_mode: int, system_status: int,
                     autopilot: int = MAV_AUTOPILOT_PX4) -> Message:
    """HEARTBEAT of a quadrotor (MAVLink 2: mavlink_version 3)."""
    return mav2.MAVLink_heartbeat_message(MAV_TYPE_QUADROTOR, autopilot, base_mode,
                                          custom_mode, system_status, 3)


def encode_command_ack(command: int, result: int, target_system: int,
                       target_component: int) -> Message:
    return mav2.MAVLink_command_ack_message(command, result, 0, 0, target_system,
                                            target_component)


def encode_statustext(severity: int, text: str, text_id: int = 0) -> list[Message]:
    """STATUSTEXT: one message (id 0) for up to 50 characters; a longer text in chunks of 50
    sharing ``text_id`` (1..65535) with chunk_seq 0, 1, ..., the last one shorter than 50 (an
    empty one if the text fills the chunks), as MAVLink's STATUSTEXT and PX4's mavlink_log
    send it."""
    raw = text.encode("ascii", "replace")
    if len(raw) <= 50:
        return [mav2.MAVLink_statustext_message(severity, raw, 0, 0)]
    tid = (text_id - 1) % 65535 + 1
    chunks = [raw[i:i + 50] for i in range(0, len(raw), 50)]
    if len(chunks[-1]) == 50:
        chunks.append(b"")
    return [mav2.MAVLink_statustext_message(severity, c, tid, i) for i, c in enumerate(chunks)]


def encode_param_value(name: str, value: float | int, is_int: bool, count: int,
                       index: int) -> Message:
    wire, ptype = param_to_wire(value, is_int)
    return mav2.MAVLink_param_value_message(name.encode("ascii"), wire, ptype, count, index)


def encode_param_value_cast(name: str, value: float, param_type: int, count: int,
                            index: int) -> Message:
    """PARAM_VALUE as ArduPilot sends it: the value as a float (C cast, not bytewise) with the
    declared MAV_PARAM_TYPE (``GCS_Param.cpp``)."""
    return mav2.MAVLink_param_value_message(name.encode("ascii"), float(value), param_type,
                                            count, index)


def encode_gps_global_origin(lat_deg: float, lon_deg: float, alt_m: float,
                             time_usec: int) -> Message:
    """GPS_GLOBAL_ORIGIN: the EKF origin (degE7, mm AMSL)."""
    return mav2.MAVLink_gps_global_origin_message(int(round(lat_deg * 1e7)),
                                                  int(round(lon_deg * 1e7)),
                                                  int(round(alt_m * 1000)), time_usec)


def encode_message_interval(message_id: int, interval_us: int) -> Message:
    return mav2.MAVLink_message_interval_message(message_id, interval_us)


def encode_autopilot_version(uid: int, capabilities: int, flight_sw_version: int,
                             custom_version: bytes = b"") -> Message:
    """AUTOPILOT_VERSION: the personality's capabilities and version (PX4 and ArduPilot: major
    << 24 | minor << 16 | patch << 8 | FIRMWARE_VERSION_TYPE); ``custom_version`` the first 8
    characters of the git hash (ArduPilot's flight_custom_version)."""
    custom = list(custom_version[:8].ljust(8, b"\0"))
    return mav2.MAVLink_autopilot_version_message(
        capabilities, flight_sw_version, flight_sw_version, 0, 0, custom, [0] * 8, [0] * 8,
        0, 0, uid)


def encode_protocol_version() -> Message:
    """PROTOCOL_VERSION as PX4 answers it: MAVLink 2 (200), accepts 1 and 2."""
    return MAVLinkProtocolVersionMessage(200, 100, 200)


def encode_component_metadata(time_boot_ms: int) -> Message:
    return MAVLinkComponentMetadataMessage(time_boot_ms, 0, COMPONENT_METADATA_URI)


def encode_ftp(payload: list[int], target_system: int) -> Message:
    return mav2.MAVLink_file_transfer_protocol_message(0, target_system, 0, payload)


def encode_mission(r: Reply, target_system: int, target_component: int) -> Message:
    """One mission-protocol reply."""
    if r.kind == "COUNT":
        return mav2.MAVLink_mission_count_message(target_system, target_component, r.count,
                                                  r.mission_type)
    if r.kind == "REQUEST_INT":
        return mav2.MAVLink_mission_request_int_message(target_system, target_component, r.seq,
                                                        r.mission_type)
    if r.kind == "ACK":
        return mav2.MAVLink_mission_ack_message(target_system, target_component, r.result,
                                                r.mission_type)
    if r.kind == "CURRENT":
        return mav2.MAVLink_mission_current_message(r.seq, r.count)
    i = r.item
    assert i is not None
    if r.kind == "ITEM_INT":
        return mav2.MAVLink_mission_item_int_message(
            target_system, target_component, i.seq, i.frame, i.command, i.current,
            i.autocontinue, i.param1, i.param2, i.param3, i.param4, i.x, i.y, i.z,
            i.mission_type)
    glob = i.frame in (0, 3, 5, 6, 10, 11)
    return mav2.MAVLink_mission_item_message(
        target_system, target_component, i.seq, i.frame, i.command, i.current, i.autocontinue,
        i.param1, i.param2, i.param3, i.param4, i.x * 1e-7 if glob else float(i.x),
        i.y * 1e-7 if glob else float(i.y), i.z, i.mission_type)


def encode_mission_current(seq: int, total: int, state: int) -> Message:
    return mav2.MAVLink_mission_current_message(seq, total, state, 0)


def encode_mission_item_reached(seq: int) -> Message:
    return mav2.MAVLink_mission_item_reached_message(seq)


def encode_timesync(tc1: int, ts1: int) -> Message:
    return mav2.MAVLink_timesync_message(tc1, ts1)


def encode_ping(time_usec: int, seq: int, target_system: int, target_component: int) -> Message:
    return mav2.MAVLink_ping_message(time_usec, seq, target_system, target_component)
