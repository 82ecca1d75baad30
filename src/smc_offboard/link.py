"""The offboard side's MAVLink adapter: the only module here that imports pymavlink.

* :func:`connect` and :func:`open_log` go through ``mavutil.mavlink_connection``, which takes
  ``udpin:``, ``udpout:``, ``tcp:``, serial devices and ``.tlog`` files alike.
* :class:`TlogWriter` writes a MAVProxy-compatible ``.tlog`` (8-byte big-endian microseconds
  since the Unix epoch, then the raw frame), flushed after every write.
* The codec functions translate messages to and from the paper's frames through
  :mod:`smc_offboard.frames` and are pure (no sockets): they are tested without a link.
"""

from __future__ import annotations

import math
import os
import struct
import time
from pathlib import Path
from typing import IO, Any

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

from smc_offboard import frames  # noqa: E402
from smc_offboard.log_schema import SMC_ARRAY_ID, SMC_ARRAY_NAME, SMC_FIELDS  # noqa: E402
from smc_offboard.types import Vec3  # noqa: E402

Message = Any  # a pymavlink MAVLink_message
MAVLink = mavlink.MAVLink

#: Identity of the offboard process on the wire (MAV_COMP_ID_ONBOARD_COMPUTER).
OFFBOARD_SYSID = 1
OFFBOARD_COMPID = 191


def connect(url: str, source_system: int = OFFBOARD_SYSID,
            source_component: int = OFFBOARD_COMPID) -> Any:
    """A MAVLink 2 connection from a pymavlink connection string."""
    return mavutil.mavlink_connection(url, source_system=source_system,
                                      source_component=source_component, dialect="ardupilotmega",
                                      autoreconnect=True)


def open_log(path: str | Path) -> Any:
    """A ``.tlog`` reader that skips corrupted bytes (``BAD_DATA``) instead of stopping."""
    return mavutil.mavlink_connection(str(path), dialect="ardupilotmega", robust_parsing=True,
                                      notimestamps=False)


class TlogWriter:
    """Append messages to a ``.tlog`` with wall-clock timestamps; flushed as it goes."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._f: IO[bytes] = open(self.path, "wb")  # noqa: SIM115

    def write(self, msg: Message, unix_time_s: float | None = None) -> None:
        buf = msg.get_msgbuf()
        if not buf:
            return
        usec = int((time.time() if unix_time_s is None else unix_time_s) * 1e6)
        self._f.write(struct.pack(">Q", usec) + bytes(buf))
        self._f.flush()

    def close(self) -> None:
        if not self._f.closed:
            self._f.flush()
            self._f.close()


def packer(source_system: int = OFFBOARD_SYSID, source_component: int = OFFBOARD_COMPID) -> (
        MAVLink):
    """A MAVLink 2 encoder with no transport, for messages that only go into the log."""
    m = MAVLink(None, srcSystem=source_system, srcComponent=source_component)
    m.robust_parsing = True
    return m


def pack(m: MAVLink, msg: Message) -> Message:
    """Give ``msg`` its wire bytes (sequence number, CRC) without sending it."""
    msg.pack(m)
    m.seq = (m.seq + 1) % 256
    return msg


# ------------------------------------------------------------------------------- decoding
def _finite(*vals: float) -> bool:
    return all(math.isfinite(v) for v in vals)


def attitude_enu(msg: Message) -> tuple[Vec3, Vec3] | None:
    """ATTITUDE (FRD w.r.t. NED) -> (Euler ENU/FLU, body rates FLU); None if not finite."""
    e = (msg.roll, msg.pitch, msg.yaw)
    w = (msg.rollspeed, msg.pitchspeed, msg.yawspeed)
    if not _finite(*e, *w):
        return None
    return frames.euler_ned_to_enu(e), frames.frd_to_flu(w)


def attitude_quaternion_enu(msg: Message) -> tuple[Vec3, Vec3] | None:
    """ATTITUDE_QUATERNION -> (Euler ENU/FLU, body rates FLU); None if not finite or zero."""
    q = (msg.q1, msg.q2, msg.q3, msg.q4)
    w = (msg.rollspeed, msg.pitchspeed, msg.yawspeed)
    if not _finite(*q, *w):
        return None
    try:
        q_enu = frames.quat_ned_to_enu(frames.quat_normalise(q))
    except ValueError:
        return None
    return frames.euler_from_quat(q_enu), frames.frd_to_flu(w)


def local_position_enu(msg: Message) -> tuple[Vec3, Vec3] | None:
    """LOCAL_POSITION_NED -> (position ENU, velocity ENU); None if not finite."""
    p = (msg.x, msg.y, msg.z)
    v = (msg.vx, msg.vy, msg.vz)
    if not _finite(*p, *v):
        return None
    return frames.ned_to_enu(p), frames.ned_to_enu(v)


def smc_values(msg: Message) -> dict[str, float] | None:
    """The offboard's internals of a ``DEBUG_FLOAT_ARRAY`` named ``SMC``, else None."""
    if msg.get_type() != "DEBUG_FLOAT_ARRAY" or msg.array_id != SMC_ARRAY_ID:
        return None
    name = msg.name.decode() if isinstance(msg.name, bytes) else msg.name
    if name.rstrip("\x00") != SMC_ARRAY_NAME:
        return None
    return dict(zip(SMC_FIELDS, msg.data[:len(SMC_FIELDS)], strict=True))


def smc_array(time_usec: int, values: dict[str, float]) -> Message:
    """A ``DEBUG_FLOAT_ARRAY`` carrying :data:`SMC_FIELDS` (missing ones as 0)."""
    data = [float(values.get(k, 0.0)) for k in SMC_FIELDS]
    data += [0.0] * (58 - len(data))
    return mavlink.MAVLink_debug_float_array_message(time_usec, SMC_ARRAY_NAME.encode(),
                                                     SMC_ARRAY_ID, data)


def statustext_str(msg: Message) -> str:
    """STATUSTEXT text without padding."""
    t = msg.text
    if isinstance(t, bytes):
        t = t.decode("utf-8", "replace")
    return t.rstrip("\x00")
