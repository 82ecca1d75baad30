"""What the commander answers in: MAV_RESULT, MAV_SEVERITY, MAV_STATE, the event a STATUSTEXT
carries, and the COMPONENT_ARM_DISARM magic that skips the checks."""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

#: COMPONENT_ARM_DISARM param2 magic that skips the checks.
FORCE_MAGIC = 21196


class Result(IntEnum):
    """MAV_RESULT."""

    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4


class Severity(IntEnum):
    """MAV_SEVERITY."""

    EMERGENCY = 0
    CRITICAL = 2
    WARNING = 4
    NOTICE = 5
    INFO = 6


class SystemStatus(IntEnum):
    """MAV_STATE."""

    STANDBY = 3
    ACTIVE = 4
    CRITICAL = 5


@dataclass(frozen=True, slots=True)
class Event:
    """One STATUSTEXT to send."""

    severity: Severity
    text: str
