"""The MAVLink 2 codec of one link: pymavlink's parser/packer with robust parsing, optional
signing (:data:`SIGNED_ONLY` must be signed), and the sorting of parsed frames into messages
and drop counts (:class:`RxStats`)."""

from __future__ import annotations

import time
from dataclasses import dataclass

from smc_sitl.mavlink_dialect import Message, mav2

#: Messages that must be signed when signing is on (commands, setpoints, modes, uploads).
SIGNED_ONLY = frozenset({mav2.MAVLINK_MSG_ID_COMMAND_LONG, mav2.MAVLINK_MSG_ID_COMMAND_INT,
                         mav2.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET,
                         mav2.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED,
                         mav2.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT,
                         mav2.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET,
                         mav2.MAVLINK_MSG_ID_PARAM_SET, mav2.MAVLINK_MSG_ID_SET_MODE,
                         mav2.MAVLINK_MSG_ID_MISSION_COUNT, mav2.MAVLINK_MSG_ID_MISSION_ITEM_INT,
                         mav2.MAVLINK_MSG_ID_MISSION_ITEM, mav2.MAVLINK_MSG_ID_MISSION_CLEAR_ALL,
                         mav2.MAVLINK_MSG_ID_MISSION_SET_CURRENT,
                         mav2.MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL})


@dataclass
class RxStats:
    """Datagrams and messages dropped on one link, by reason; ``mavlink1``: MAVLink 1 frames
    read."""

    not_mavlink: int = 0
    mavlink1: int = 0
    unknown_id: int = 0
    bad_signature: int = 0
    truncated: int = 0

    @property
    def total(self) -> int:
        """Dropped (MAVLink 1 frames are counted in ``mavlink1`` but read, not dropped)."""
        return self.not_mavlink + self.unknown_id + self.bad_signature + self.truncated


def _signing_timestamp() -> int:
    """MAVLink signing time: 10 us units since 2015-01-01."""
    return int((time.time() - 1420070400) * 100000)


def endpoint(system_id: int, component_id: int, signing_key: bytes | None,
             link_id: int) -> mav2.MAVLink:
    """The MAVLink 2 codec of one link: robust parsing; with a key, signed output and only
    unsigned messages outside ``SIGNED_ONLY`` accepted."""
    mav = mav2.MAVLink(None, system_id, component_id)
    mav.robust_parsing = True
    if signing_key is not None:
        s = mav.signing
        s.secret_key = signing_key
        s.sign_outgoing = True
        s.link_id = link_id
        s.timestamp = _signing_timestamp()
        s.allow_unsigned_callback = lambda _mav, msg_id: msg_id not in SIGNED_ONLY
    return mav


def read_frames(mav: mav2.MAVLink, stats: RxStats, data: bytes, out: list[Message]) -> bool:
    """Parse ``data`` with ``mav``, append the good messages to ``out`` (MAVLink 1 ones read and
    counted, as PX4 reads them), count the bad ones in ``stats``; True if any was good."""
    good = False
    try:
        msgs = mav.parse_buffer(data) or []
    except Exception:  # noqa: BLE001 - pymavlink may raise anything on hostile bytes
        msgs = []
        stats.not_mavlink += 1
    for m in msgs:
        if isinstance(m, mav2.MAVLink_bad_data):
            if "signature" in str(getattr(m, "reason", "")):
                stats.bad_signature += 1
            else:
                stats.not_mavlink += 1
        elif isinstance(m, mav2.MAVLink_unknown):
            stats.unknown_id += 1
        else:
            if m._msgbuf[0] != mav2.PROTOCOL_MARKER_V2:
                stats.mavlink1 += 1
            out.append(m)
            good = True
    return good
