"""What every personality declares: the parameters it adds to the table and its identity on
the wire (AUTOPILOT_VERSION)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class ExtraParam:
    """A parameter the personality adds to the table (not in ``params/sitl.yaml``): its name,
    default, type, bounds, and whether a PARAM_SET may change it."""

    name: str
    default: float
    is_int: bool = False
    lo: float | None = None
    hi: float | None = None
    writable: bool = True
    doc: str = ""


@dataclass(frozen=True, slots=True)
class Identity:
    """AUTOPILOT_VERSION of the personality: flight_sw_version encoded as the autopilot does,
    the protocol capability bits, its MAV_AUTOPILOT number and the git hash it reports
    (flight_custom_version; PX4's SITL sends none)."""

    autopilot: int
    flight_sw_version: int
    capabilities: int
    name: str
    git_hash: bytes = b""
