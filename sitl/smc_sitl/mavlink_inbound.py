"""What a MAVLink message means to the SITL: the typed inbound values the decoders make (one
per message kind) and :class:`BadInputError` for well-formed but unacceptable messages."""

from __future__ import annotations

from dataclasses import dataclass

from smc_sitl import setpoints as sps
from smc_sitl.mission import MissionItem
from smc_sitl.setpoints import Setpoint


class BadInputError(ValueError):
    """A message that is well-formed MAVLink but not acceptable; the text says why."""


@dataclass(frozen=True, slots=True)
class CommandIn:
    """COMMAND_LONG or COMMAND_INT (x, y as raw integers in params 5, 6 for COMMAND_INT)."""

    command: int
    params: tuple[float, float, float, float, float, float, float]
    target_component: int
    is_int: bool
    target_system: int = 1
    frame: int = 0


@dataclass(frozen=True, slots=True)
class SetpointIn:
    """A setpoint; ``frame`` (MAV_FRAME) says how a position setpoint is to be made local
    (:func:`smc_sitl.setpoints.resolve_local` / ``resolve_global``)."""

    setpoint: Setpoint
    frame: int = sps.FRAME_LOCAL_NED


@dataclass(frozen=True, slots=True)
class SetModeIn:
    """The legacy SET_MODE message (QGroundControl and MAVROS send it)."""

    base_mode: int
    custom_mode: int


@dataclass(frozen=True, slots=True)
class MissionIn:
    """A mission-protocol message: ``kind`` REQUEST_LIST, REQUEST_INT, REQUEST, COUNT, ITEM,
    ACK, CLEAR_ALL or SET_CURRENT; ``item`` for ITEM (float items made int)."""

    kind: str
    mission_type: int = 0
    seq: int = 0
    count: int = 0
    item: MissionItem | None = None


@dataclass(frozen=True, slots=True)
class FtpIn:
    payload: bytes


@dataclass(frozen=True, slots=True)
class ParamListIn:
    pass


@dataclass(frozen=True, slots=True)
class ParamReadIn:
    name: str
    index: int


@dataclass(frozen=True, slots=True)
class ParamSetIn:
    name: str
    value: float


@dataclass(frozen=True, slots=True)
class TimesyncIn:
    tc1: int
    ts1: int


@dataclass(frozen=True, slots=True)
class GuidedStopIn:
    """A guided-mode target ArduCopter refuses and answers by stopping (``mode_guided.init``:
    hold where it is); ``why`` says which rule."""

    why: str


@dataclass(frozen=True, slots=True)
class DataStreamIn:
    """REQUEST_DATA_STREAM (ArduPilot's stream groups): group id, rate (Hz), start/stop."""

    stream_id: int
    rate_hz: int
    start: bool


@dataclass(frozen=True, slots=True)
class PingIn:
    time_usec: int
    seq: int
    source_system: int
    source_component: int


Inbound = (CommandIn | SetpointIn | ParamListIn | ParamReadIn | ParamSetIn | TimesyncIn | PingIn
           | SetModeIn | MissionIn | FtpIn | DataStreamIn | GuidedStopIn)
