"""What an offboard flight asks of a serial link, in bytes per second each way (pure arithmetic).

A serial byte is 10 bits on the wire (8N1: start, 8 data, stop), so ``BAUD`` carries
``BAUD / 10`` bytes per second in each direction (a UART is full duplex: the two directions do
not share it). A MAVLink 2 frame is a 10-byte header, the payload, a 2-byte CRC and, when
signed, a 13-byte signature; the payload length is pymavlink's encoding of every field,
extensions included (MAVLink 2 trims trailing zero bytes, so a frame is at most this long: the
need computed here is an upper bound).

What the flight needs in its steady state: downstream the streams it requests at the control
rate (:data:`CONTROL_RATE_STREAMS`) and at fixed rates (:data:`FIXED_RATE_STREAMS`, with the
autopilot's HEARTBEAT); upstream one setpoint per control step (its message by output,
:data:`SETPOINT_MESSAGES`) and our HEARTBEAT. It fits when each direction stays within
:data:`USABLE_SHARE` of the link: half, as PX4 plans its own streams on a serial port (its
MAVLink data rate defaults to baud / 20 bytes/s and it slows its streams to fit), and a link
loaded to half keeps its queues (the round trip) short; the rest is left to the autopilot's
own messages (status, text, acknowledgements) and to the 2 s TIMESYNC probe before arming,
whose round trip is the next check's.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from smc_offboard.wire.link import mavlink

BITS_PER_BYTE = 10
HEADER_BYTES = mavlink.HEADER_LEN_V2
CRC_BYTES = 2
SIGNATURE_BYTES = mavlink.MAVLINK_SIGNATURE_BLOCK_LEN
#: The share of each direction the flight may plan for (PX4's default: baud / 20 B/s).
USABLE_SHARE = 0.5

#: Requested at the control rate (``Session.request_streams``).
CONTROL_RATE_STREAMS = ("ATTITUDE", "LOCAL_POSITION_NED", "HIL_STATE_QUATERNION")
#: Requested at a fixed rate (Hz), and the autopilot's HEARTBEAT.
FIXED_RATE_STREAMS = {"EXTENDED_SYS_STATE": 5.0, "HEARTBEAT": 1.0}
#: The setpoint message of each output.
SETPOINT_MESSAGES = {"actuator": "SET_ACTUATOR_CONTROL_TARGET", "rates": "SET_ATTITUDE_TARGET",
                     "attitude": "SET_ATTITUDE_TARGET",
                     "position": "SET_POSITION_TARGET_LOCAL_NED"}


def payload_bytes(msg_id: int) -> int:
    """The full payload of message ``msg_id`` as pymavlink encodes it (extensions included)."""
    return int(mavlink.mavlink_map[msg_id].unpacker.size)


def frame_bytes(name: str, signed: bool = False) -> int:
    """The MAVLink 2 frame of message ``name`` (e.g. ``"ATTITUDE"``) at its longest."""
    msg_id = getattr(mavlink, f"MAVLINK_MSG_ID_{name}")
    return (HEADER_BYTES + payload_bytes(msg_id) + CRC_BYTES
            + (SIGNATURE_BYTES if signed else 0))


def link_bytes_per_s(baud: float) -> float:
    """What a serial link carries in one direction (bytes/s)."""
    return baud / BITS_PER_BYTE


@dataclass(frozen=True)
class Direction:
    """One direction's need: ``per_step`` bytes each control step, ``fixed`` bytes/s besides."""

    per_step: int
    fixed: float

    def at(self, rate_hz: float) -> float:
        """Bytes per second at control rate ``rate_hz``."""
        return self.per_step * rate_hz + self.fixed

    def max_rate(self, usable_bytes_s: float) -> float:
        """The highest control rate that fits in ``usable_bytes_s`` (0 if none does)."""
        return max(0.0, (usable_bytes_s - self.fixed) / self.per_step)


@dataclass(frozen=True)
class LinkNeed:
    """What a flight sends (``up``, to the autopilot) and receives (``down``)."""

    up: Direction
    down: Direction

    def max_rate(self, baud: float) -> float:
        """The highest control rate both directions fit in :data:`USABLE_SHARE` of ``baud``."""
        usable = USABLE_SHARE * link_bytes_per_s(baud)
        return min(self.up.max_rate(usable), self.down.max_rate(usable))

    def fits(self, rate_hz: float, baud: float) -> bool:
        usable = USABLE_SHARE * link_bytes_per_s(baud)
        return self.up.at(rate_hz) <= usable and self.down.at(rate_hz) <= usable


def link_need(output: str, signed: bool, streams: tuple[str, ...] = CONTROL_RATE_STREAMS,
              fixed: Mapping[str, float] = FIXED_RATE_STREAMS) -> LinkNeed:
    """The need of a flight with ``output``'s setpoints, signed or not."""
    up = Direction(frame_bytes(SETPOINT_MESSAGES[output], signed),
                   float(frame_bytes("HEARTBEAT", signed)))
    down = Direction(sum(frame_bytes(n, signed) for n in streams),
                     sum(frame_bytes(n, signed) * hz for n, hz in fixed.items()))
    return LinkNeed(up, down)


def fitting_rate(need: LinkNeed, baud: float) -> int:
    """The highest whole control rate (Hz) that fits (0 if none does)."""
    return max(0, math.floor(need.max_rate(baud) + 1e-9))


__all__ = ["BITS_PER_BYTE", "CONTROL_RATE_STREAMS", "CRC_BYTES", "FIXED_RATE_STREAMS",
           "HEADER_BYTES", "SETPOINT_MESSAGES", "SIGNATURE_BYTES", "USABLE_SHARE", "Direction",
           "LinkNeed", "fitting_rate", "frame_bytes", "link_bytes_per_s", "link_need",
           "payload_bytes"]
