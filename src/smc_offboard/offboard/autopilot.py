"""What the autopilot on the link accepts: its firmware version and the output path (no I/O).

After the HEARTBEAT the offboard asks a PX4 for AUTOPILOT_VERSION (MAV_CMD_REQUEST_MESSAGE 148,
falling back to MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES) and, when ``--output`` is not given,
picks the lowest-level path the autopilot takes (:func:`choose_output`):

* PX4 <= 1.13: ``actuator`` (SET_ACTUATOR_CONTROL_TARGET; the built-in SITL reports 1.13);
* PX4 >= 1.14: ``rates`` (SET_ACTUATOR_CONTROL_TARGET was removed with the control allocator);
* a PX4 that does not say its version: ``rates``, the path every PX4 with OFFBOARD takes;
* ArduPilot and any other autopilot: ``rates`` (SET_ATTITUDE_TARGET in GUIDED).

``flight_sw_version`` is encoded as PX4 does (``px4_firmware_version()``):
``major << 24 | minor << 16 | patch << 8 | type``, type a FIRMWARE_VERSION_TYPE.
"""

from __future__ import annotations

from dataclasses import dataclass

from smc_offboard.wire import flight_modes as fm

#: FIRMWARE_VERSION_TYPE -> suffix; OFFICIAL (255) has none.
_TYPES = {0: "dev", 64: "alpha", 128: "beta", 192: "rc", 255: ""}

#: The last PX4 release that takes SET_ACTUATOR_CONTROL_TARGET.
PX4_LAST_ACTUATOR = (1, 13)


@dataclass(frozen=True, slots=True)
class FirmwareVersion:
    major: int
    minor: int
    patch: int
    type: int = 255

    @classmethod
    def decode(cls, flight_sw_version: int) -> FirmwareVersion | None:
        """AUTOPILOT_VERSION.flight_sw_version; None for 0 (no version reported)."""
        v = int(flight_sw_version) & 0xFFFFFFFF
        if v == 0:
            return None
        return cls((v >> 24) & 0xFF, (v >> 16) & 0xFF, (v >> 8) & 0xFF, v & 0xFF)

    def encode(self) -> int:
        return (self.major << 24) | (self.minor << 16) | (self.patch << 8) | self.type

    def __str__(self) -> str:
        suffix = _TYPES.get(self.type, f"type {self.type}")
        return f"{self.major}.{self.minor}.{self.patch}" + (f" {suffix}" if suffix else "")


def autopilot_name(autopilot: int) -> str:
    if autopilot == fm.MAV_AUTOPILOT_PX4:
        return "PX4"
    if autopilot == fm.MAV_AUTOPILOT_ARDUPILOTMEGA:
        return "ArduPilot"
    return f"MAV_AUTOPILOT {autopilot}"


def takes_actuator(autopilot: int, version: FirmwareVersion | None) -> bool | None:
    """Whether SET_ACTUATOR_CONTROL_TARGET is accepted; None when it cannot be told (a PX4
    that did not say its version)."""
    if autopilot != fm.MAV_AUTOPILOT_PX4:
        return False
    if version is None:
        return None
    return (version.major, version.minor) <= PX4_LAST_ACTUATOR


@dataclass(frozen=True, slots=True)
class OutputChoice:
    mode: str
    reason: str


def choose_output(autopilot: int, version: FirmwareVersion | None,
                  waited_s: float) -> OutputChoice:
    """The lowest-level output path ``autopilot`` (at ``version``, None when it did not answer
    within ``waited_s``) accepts, and why, in one phrase."""
    name = autopilot_name(autopilot)
    if autopilot == fm.MAV_AUTOPILOT_PX4:
        if version is None:
            return OutputChoice("rates", f"PX4 did not report its version within {waited_s:g} s: "
                                         "SET_ATTITUDE_TARGET body rates, which every PX4 "
                                         "takes (--output actuator for PX4 <= 1.13)")
        if takes_actuator(autopilot, version):
            return OutputChoice("actuator", f"PX4 {version} takes SET_ACTUATOR_CONTROL_TARGET "
                                            "(PX4 <= 1.13)")
        return OutputChoice("rates", f"PX4 {version} has no SET_ACTUATOR_CONTROL_TARGET "
                                     "(removed in 1.14): SET_ATTITUDE_TARGET body rates")
    return OutputChoice("rates", f"{name} takes SET_ATTITUDE_TARGET, not "
                                 "SET_ACTUATOR_CONTROL_TARGET: body rates")


def actuator_refusal(autopilot: int, version: FirmwareVersion | None) -> str | None:
    """Why an explicit ``--output actuator`` cannot fly on this autopilot, or None."""
    if takes_actuator(autopilot, version) is not False:
        return None
    if autopilot == fm.MAV_AUTOPILOT_PX4:
        return (f"PX4 {version} does not take SET_ACTUATOR_CONTROL_TARGET (removed in 1.14): "
                "use --output rates or --output attitude")
    if autopilot == fm.MAV_AUTOPILOT_ARDUPILOTMEGA:
        return ("ArduPilot does not take SET_ACTUATOR_CONTROL_TARGET: use --output rates or "
                "--output attitude")
    return None  # an autopilot we know nothing about: let it say so


__all__ = ["FirmwareVersion", "OutputChoice", "actuator_refusal", "autopilot_name",
           "choose_output", "takes_actuator"]
