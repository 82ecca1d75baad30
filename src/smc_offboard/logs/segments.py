"""The flight's structure from HEARTBEAT and STATUSTEXT: which source is the vehicle, its mode
timeline, armed intervals, OFFBOARD (PX4) / GUIDED (ArduCopter) segments and smc-offboard's
scored phase."""

from __future__ import annotations

import dataclasses
import math
import re
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

from smc_offboard.logs.reader import Heartbeat, RawLog
from smc_offboard.wire import flight_modes, link
from smc_offboard.wire.log_schema import ABORT_PREFIX, END_TEXT, START_PREFIX

#: MAV_TYPE values of multicopters (quad, coaxial, hexa, octo, tri, dodeca, deca).
MULTICOPTER_TYPES = frozenset({2, 3, 13, 14, 15, 29, 35})
#: Heartbeat types that are not vehicles (GCS, onboard controller, gimbal, ADS-B, camera...).
NOT_VEHICLE_TYPES = frozenset({6, 18, 26, 27, 30, 31, 32, 33, 34, 36, 37, 38, 39})
MAV_AUTOPILOT_INVALID = 8
#: A vehicle silent this long is out of contact (the mode timeline has a hole).
HEARTBEAT_GAP_S = 5.0


@dataclass(frozen=True)
class Vehicle:
    sysid: int
    compid: int
    autopilot: int
    type: int

    @property
    def type_name(self) -> str:
        return link.enum_name("MAV_TYPE", self.type)

    @property
    def autopilot_name(self) -> str:
        return {flight_modes.MAV_AUTOPILOT_PX4: "PX4",
                flight_modes.MAV_AUTOPILOT_ARDUPILOTMEGA: "ArduPilot"}.get(
            self.autopilot, link.enum_name("MAV_AUTOPILOT", self.autopilot))

    @property
    def is_multicopter(self) -> bool:
        return self.type in MULTICOPTER_TYPES


@dataclass(frozen=True)
class Span:
    """``[t0_s, t1_s]`` in log time; ``open_end`` if the log ends inside it."""

    t0_s: float
    t1_s: float
    label: str = ""
    open_end: bool = False

    @property
    def duration_s(self) -> float:
        return self.t1_s - self.t0_s

    def as_dict(self) -> dict[str, object]:
        d: dict[str, object] = {"t0_s": round(self.t0_s, 3), "t1_s": round(self.t1_s, 3)}
        if self.label:
            d["mode"] = self.label
        if self.open_end:
            d["open_end"] = True
        return d


def find_vehicle(heartbeats: list[Heartbeat]) -> Vehicle | None:
    """The (sysid, compid) sending the most vehicle HEARTBEATs, with its last type/autopilot."""
    n = Counter((h.sysid, h.compid) for h in heartbeats
                if h.autopilot != MAV_AUTOPILOT_INVALID and h.type not in NOT_VEHICLE_TYPES)
    if not n:
        return None
    sysid, compid = n.most_common(1)[0][0]
    last = [h for h in heartbeats if (h.sysid, h.compid) == (sysid, compid)][-1]
    return Vehicle(sysid, compid, last.autopilot, last.type)


def vehicle_heartbeats(raw: RawLog, v: Vehicle) -> list[Heartbeat]:
    return [h for h in raw.heartbeats if (h.sysid, h.compid) == (v.sysid, v.compid)]


def mode_of(v: Vehicle, h: Heartbeat) -> str:
    """The mode name; ArduPilot numbers are Copter's only on a multicopter."""
    if v.autopilot == flight_modes.MAV_AUTOPILOT_ARDUPILOTMEGA and not v.is_multicopter:
        return f"MODE({h.custom_mode})"
    return flight_modes.mode_name(h.autopilot, h.custom_mode)


def _runs(hbs: list[Heartbeat], key: Callable[[Heartbeat], object], end_s: float,
          split_gaps: bool = False) -> list[tuple[float, float, object]]:
    """Spans of constant ``key(h)``, each from its first HEARTBEAT to the next change; with
    ``split_gaps``, a silence longer than :data:`HEARTBEAT_GAP_S` ends a span 1 s after the
    last HEARTBEAT before it."""
    out: list[tuple[float, float, object]] = []
    prev_t = -math.inf
    for h in hbs:
        k = key(h)
        gap = split_gaps and h.t - prev_t > HEARTBEAT_GAP_S
        prev = prev_t
        prev_t = h.t
        if out and out[-1][2] == k and not gap:
            continue
        if out:
            out[-1] = (out[-1][0], min(h.t, prev + 1.0) if gap else h.t, out[-1][2])
        out.append((h.t, end_s, k))
    if split_gaps and out and end_s - prev_t > HEARTBEAT_GAP_S:
        out[-1] = (out[-1][0], prev_t + 1.0, out[-1][2])
    return out


def silences(raw: RawLog, v: Vehicle) -> list[Span]:
    """Spans longer than :data:`HEARTBEAT_GAP_S` without a vehicle HEARTBEAT."""
    t = [h.t for h in vehicle_heartbeats(raw, v)]
    ends = [*t[1:], raw.duration_s]
    return [Span(a, b) for a, b in zip(t, ends) if b - a > HEARTBEAT_GAP_S]


def mode_timeline(raw: RawLog, v: Vehicle) -> list[Span]:
    hbs = vehicle_heartbeats(raw, v)
    return [Span(t0, t1, str(m)) for t0, t1, m in _runs(hbs, lambda h: mode_of(v, h),
                                                         raw.duration_s, split_gaps=True)]


def armed_intervals(raw: RawLog, v: Vehicle) -> list[Span]:
    hbs = vehicle_heartbeats(raw, v)
    runs = _runs(hbs, lambda h: bool(h.base_mode & flight_modes.MAV_MODE_FLAG_SAFETY_ARMED),
                 raw.duration_s)
    return [Span(t0, t1, open_end=i == len(runs) - 1) for i, (t0, t1, armed) in enumerate(runs)
            if armed]


def offboard_segments(raw: RawLog, v: Vehicle) -> list[Span]:
    """Spans in PX4 OFFBOARD or ArduCopter GUIDED / GUIDED_NOGPS."""
    if not v.is_multicopter:
        return []
    hbs = vehicle_heartbeats(raw, v)
    runs = _runs(hbs, lambda h: mode_of(v, h) if flight_modes.is_offboard(
        h.autopilot, h.custom_mode) else None, raw.duration_s)
    return [Span(t0, t1, str(m), open_end=i == len(runs) - 1)
            for i, (t0, t1, m) in enumerate(runs) if m is not None]


_START = re.compile(re.escape(START_PREFIX) + r"\s+(.*)")


@dataclass(frozen=True)
class ScoredPhase:
    """smc-offboard's ``SMC start ...`` marker fields, and whether ``SMC end`` followed."""

    t0_s: float
    fields: dict[str, str]
    ended: bool
    cut: str | None = None  # the field dropped because the marker was cut at 50 bytes
    aborted: str | None = None  # smc-offboard's "SMC aborted: <reason> at t=..." text


def scored_phases(raw: RawLog) -> list[ScoredPhase]:
    out: list[ScoredPhase] = []
    for s in raw.statustexts:
        m = _START.match(s.text)
        if m:
            tokens = m.group(1).split()
            cut = tokens.pop().split("=")[0] if s.maybe_cut and tokens else None
            fields = dict(kv.split("=", 1) for kv in tokens if "=" in kv)
            out.append(ScoredPhase(s.t, fields, False, cut))
        elif s.text.strip() == END_TEXT and out and not out[-1].ended:
            out[-1] = dataclasses.replace(out[-1], ended=True)
        elif s.text.startswith(ABORT_PREFIX) and out and not out[-1].ended:
            out[-1] = dataclasses.replace(out[-1], aborted=s.text[len(ABORT_PREFIX):].strip())
    return out
