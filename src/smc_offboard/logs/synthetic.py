"""Synthetic flight logs with known contents, for the tests and ``bench/log_speed.py``.

:func:`write_flight` writes a ``.tlog`` as smc-offboard would record a flight: the vehicle's
HEARTBEAT (1 Hz; disarmed, then armed in OFFBOARD or GUIDED over the history, then disarmed),
its ATTITUDE / ATTITUDE_QUATERNION / LOCAL_POSITION_NED per sample (converted to NED/FRD by
:mod:`smc_offboard.core.frames`), and optionally the SMC arrays with their start/end markers and a
POSITION_TARGET_LOCAL_NED of the references.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from smc_offboard.core import frames
from smc_offboard.wire import flight_modes, link
from smc_offboard.wire.log_schema import ABORT_PREFIX, END_TEXT, PHASES, SMC_FIELDS, START_PREFIX

MAV_SEVERITY_INFO = 6
MAV_STATE_STANDBY, MAV_STATE_ACTIVE = 3, 4


@dataclass(frozen=True)
class FlightSpec:
    """What goes into the log besides the history."""

    smc_arrays: bool = True
    telemetry: bool = True
    position_target: bool = False
    offboard: bool = True  # armed in OFFBOARD / GUIDED, else in the idle mode
    cut_marker: bool = False  # the start marker in one STATUSTEXT, cut at 50 bytes
    aborted: str | None = None  # end the scored phase with "SMC aborted: <this>", not "SMC end"
    autopilot: int = flight_modes.MAV_AUTOPILOT_PX4
    vehicle_type: int = 2
    start_unix_s: float = 1.7e9
    boot_at_start_s: float = 20.0  # the vehicle's boot time at t_s = 0
    lead_s: float = 3.0  # log time before the first sample (disarmed)
    scenario: str = "synthetic"
    controller: str = "sosmc"
    rate_hz: float = 100.0

    @property
    def offboard_mode(self) -> int:
        if self.autopilot == flight_modes.MAV_AUTOPILOT_ARDUPILOTMEGA:
            return flight_modes.ARDUCOPTER["GUIDED"]
        return flight_modes.px4_custom_mode(flight_modes.PX4Main.OFFBOARD)

    @property
    def idle_mode(self) -> int:
        if self.autopilot == flight_modes.MAV_AUTOPILOT_ARDUPILOTMEGA:
            return flight_modes.ARDUCOPTER["STABILIZE"]
        return flight_modes.px4_custom_mode(flight_modes.PX4Main.POSCTL)


def _row(h: Mapping[str, np.ndarray], k: int) -> dict[str, float]:
    return {c: float(v[k]) for c, v in h.items()}


def write_flight(path: str | Path, h: Mapping[str, np.ndarray],
                 spec: FlightSpec = FlightSpec()) -> int:
    """Write the flight of history ``h`` (:mod:`smc_offboard.core.history` columns) to ``path``;
    returns the number of messages written."""
    out = link.TlogWriter(path)
    veh = link.packer(1, 1)
    off = link.packer(link.OFFBOARD_SYSID, link.OFFBOARD_COMPID)
    n = 0
    t_s = np.asarray(h["t_s"], dtype=float)
    t_end = float(t_s[-1])
    base = spec.start_unix_s + spec.lead_s

    def put(m: link.MAVLink, msg: link.Message, unix_s: float) -> None:
        nonlocal n
        out.write(link.pack(m, msg), unix_s)
        n += 1

    def heartbeat(t: float) -> None:
        flying = 0.0 <= t <= t_end
        base_mode = flight_modes.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
            flight_modes.MAV_MODE_FLAG_SAFETY_ARMED if flying else 0)
        put(veh, veh.heartbeat_encode(spec.vehicle_type, spec.autopilot, base_mode,
                                      spec.offboard_mode if flying and spec.offboard
                                      else spec.idle_mode,
                                      MAV_STATE_ACTIVE if flying else MAV_STATE_STANDBY),
            base + t)

    next_hb = -spec.lead_s
    while next_hb < 0.0:
        heartbeat(next_hb)
        next_hb += 1.0
    if spec.smc_arrays:
        text = (f"{START_PREFIX} scenario={spec.scenario} controller={spec.controller} "
                f"output=actuator rate_hz={spec.rate_hz:g}")
        for msg in ([link.statustext(text)] if spec.cut_marker else
                    link.statustext_chunks(off, MAV_SEVERITY_INFO, text)):
            put(off, msg, base)
    for k, t in enumerate(t_s):
        while next_hb <= t:
            heartbeat(next_hb)
            next_hb += 1.0
        r = _row(h, k)
        unix, boot_ms = base + t, int(round((spec.boot_at_start_s + t) * 1e3))
        if spec.telemetry:
            e_ned = frames.euler_enu_to_ned((r["phi"], r["theta"], r["psi"]))
            w_frd = frames.flu_to_frd((r["p"], r["q"], r["r"]))
            put(veh, veh.attitude_encode(boot_ms, *e_ned, *w_frd), unix)
            q = frames.quat_enu_to_ned(frames.quat_from_euler((r["phi"], r["theta"], r["psi"])))
            put(veh, veh.attitude_quaternion_encode(boot_ms, *q, *w_frd), unix)
            p = frames.enu_to_ned((r["x"], r["y"], r["z"]))
            v = frames.enu_to_ned((r["vx"], r["vy"], r["vz"]))
            put(veh, veh.local_position_ned_encode(boot_ms, *p, *v), unix)
        if spec.position_target:
            p = frames.enu_to_ned((r["x_ref"], r["y_ref"], r["z_ref"]))
            yaw = frames.euler_enu_to_ned((0.0, 0.0, r["psi_ref"]))[2]
            put(veh, veh.position_target_local_ned_encode(
                boot_ms, link.MAV_FRAME_LOCAL_NED, 0b100111111000, *p, 0, 0, 0, 0, 0, 0, yaw,
                0), unix)
        if spec.smc_arrays:
            vals = {c: float(r.get(c, 0.0)) for c in SMC_FIELDS}
            vals["phase"] = PHASES["scenario"]
            usec = int(round((spec.boot_at_start_s + t) * 1e6))
            put(off, link.smc_array(usec, list(vals.values())), unix)
    if spec.smc_arrays:
        end = END_TEXT if spec.aborted is None else f"{ABORT_PREFIX} {spec.aborted}"
        for msg in link.statustext_chunks(off, MAV_SEVERITY_INFO, end):
            put(off, msg, base + t_end)
    for i in range(1, 3):
        heartbeat(t_end + i)
    out.close()
    return n
