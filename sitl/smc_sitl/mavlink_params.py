"""Parameters on the wire: the NUL-padded id, and the value (PX4 carries INT32 values bytewise
in the float)."""

from __future__ import annotations

import math
import struct

from smc_sitl.mavlink_dialect import PARAM_TYPE_INT32, PARAM_TYPE_REAL32, mav2


def param_to_wire(value: float | int, is_int: bool) -> tuple[float, int]:
    """(param_value, param_type): INT32 values travel bytewise in the float, as PX4 sends them."""
    if is_int:
        return struct.unpack("<f", struct.pack("<i", int(value)))[0], PARAM_TYPE_INT32
    return float(value), PARAM_TYPE_REAL32


def param_from_wire(value: float, param_type: int) -> float:
    """The number a PARAM_SET carries; INT-typed values are read bytewise (PX4 convention)."""
    if param_type in (mav2.MAV_PARAM_TYPE_INT32, mav2.MAV_PARAM_TYPE_UINT32,
                      mav2.MAV_PARAM_TYPE_INT16, mav2.MAV_PARAM_TYPE_UINT16,
                      mav2.MAV_PARAM_TYPE_INT8, mav2.MAV_PARAM_TYPE_UINT8):
        fmt = "<I" if param_type == mav2.MAV_PARAM_TYPE_UINT32 else "<i"
        try:
            return float(struct.unpack(fmt, struct.pack("<f", value))[0])
        except (OverflowError, struct.error):
            return math.nan
    return value


def param_name(raw: str | bytes) -> str:
    """A param_id as text (NUL padding stripped)."""
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", errors="replace")
    return raw.rstrip("\x00")
