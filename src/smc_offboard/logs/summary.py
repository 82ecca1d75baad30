"""``smc-log summary``: message counts and rates, link loss, modes, armed time, duration.

Link loss per (sysid, compid) comes from gaps in the MAVLink sequence numbers (see
:class:`smc_offboard.logs.reader.SourceStats`); rates are counts over the log's duration.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any

import numpy as np

from smc_offboard.logs import segments
from smc_offboard.logs.reader import RawLog
from smc_offboard.logs.segments import Span, Vehicle
from smc_offboard.wire import flight_modes

#: A vehicle clock running this much faster or slower than the log's is worth saying.
CLOCK_RATIO_TOL = 0.05


@dataclass(frozen=True)
class Structure:
    """The vehicle and its timelines (empty without a vehicle HEARTBEAT)."""

    vehicle: Vehicle | None
    modes: list[Span]
    armed: list[Span]
    offboard: list[Span]
    silences: list[Span]


def structure(raw: RawLog) -> Structure:
    v = segments.find_vehicle(raw.heartbeats)
    if v is None:
        return Structure(None, [], [], [], [])
    return Structure(v, segments.mode_timeline(raw, v), segments.armed_intervals(raw, v),
                     segments.offboard_segments(raw, v), segments.silences(raw, v))


def _mode_seconds(modes: list[Span]) -> dict[str, float]:
    out: dict[str, float] = {}
    for s in modes:
        out[s.label] = out.get(s.label, 0.0) + s.duration_s
    return dict(sorted(out.items(), key=lambda kv: -kv[1]))


def summarize(raw: RawLog, st: Structure) -> dict[str, Any]:
    """The summary as a JSON-able object."""
    dur = raw.duration_s
    counts = sorted(raw.counts.items(), key=lambda kv: (-kv[1], kv[0]))
    out: dict[str, Any] = {
        "file": str(raw.path), "size_bytes": raw.size_bytes,
        "start_utc": None if raw.start_unix_s is None else datetime.fromtimestamp(
            raw.start_unix_s, UTC).isoformat(timespec="seconds"),
        "duration_s": round(dur, 3), "messages": raw.messages, "bad_data": raw.bad_data,
        "bad_data_bytes": raw.bad_data_bytes, "unknown_messages": raw.unknown,
        "bad_timestamps": raw.bad_timestamps, "read_error": raw.stopped,
        "counts": {k: {"count": n, "rate_hz": round(n / dur, 3) if dur > 0 else None}
                   for k, n in counts},
        "sources": [{"sysid": s, "compid": c, "received": x.received, "lost": x.lost,
                     "loss_pct": round(100.0 * x.lost / (x.received + x.lost), 2)}
                    for (s, c), x in sorted(raw.sources.items())],
        "vehicle": None,
    }
    v = st.vehicle
    if v is None:
        return out
    hbs = segments.vehicle_heartbeats(raw, v)
    out["vehicle"] = {"sysid": v.sysid, "compid": v.compid, "autopilot": v.autopilot,
                      "autopilot_name": v.autopilot_name, "type": v.type,
                      "type_name": v.type_name, "multicopter": v.is_multicopter,
                      "heartbeats": len(hbs),
                      "armed_heartbeats": sum(
                          bool(h.base_mode & flight_modes.MAV_MODE_FLAG_SAFETY_ARMED)
                          for h in hbs)}
    seconds = _mode_seconds(st.modes)
    out["modes"] = {"heartbeats": dict(Counter(segments.mode_of(v, h) for h in hbs)
                                       .most_common()),
                    "seconds": {k: round(x, 3) for k, x in seconds.items()},
                    "dominant": next(iter(seconds), None),
                    "timeline": [s.as_dict() for s in st.modes]}
    out["armed_intervals"] = [s.as_dict() for s in st.armed]
    out["armed_s"] = round(sum(s.duration_s for s in st.armed), 3)
    out["offboard_segments"] = [s.as_dict() for s in st.offboard]
    out["heartbeat_silences"] = [s.as_dict() for s in st.silences]
    out["vehicle_clock_ratio"] = clock_ratio(raw, v)
    return out


def clock_ratio(raw: RawLog, v: Vehicle) -> float | None:
    """Vehicle clock (ATTITUDE time_boot_ms) over log clock across the vehicle's ATTITUDE: about
    1 for a real flight, other values for a simulation not run in real time (lockstep)."""
    s = raw.series["attitude"].from_source(v.sysid, v.compid)
    if len(s) < 2 or np.any(np.diff(s.boot_s) < 0):  # too short, or the vehicle rebooted
        return None
    d_log = float(s.t[-1] - s.t[0])
    return round(float(s.boot_s[-1] - s.boot_s[0]) / d_log, 3) if d_log > 0 else None


def format_summary(d: dict[str, Any], top: int = 15) -> str:
    """Human-readable text of :func:`summarize`'s object."""
    lines = [f"{d['file']}: {d['size_bytes']:,} bytes, {d['duration_s']:.1f} s from "
             f"{d['start_utc'] or '?'} UTC, {d['messages']:,} messages, "
             f"{d['bad_data']} BAD_DATA ({d['bad_data_bytes']:,} bytes skipped)"]
    if d["read_error"]:
        lines.append(f"reading stopped: {d['read_error']}")
    v = d["vehicle"]
    if v is None:
        lines.append("vehicle: no vehicle HEARTBEAT")
    else:
        lines.append(f"vehicle: sysid {v['sysid']} compid {v['compid']}, autopilot "
                     f"{v['autopilot']} ({v['autopilot_name']}), type {v['type']} "
                     f"({v['type_name']}), {v['heartbeats']} HEARTBEATs "
                     f"({v['armed_heartbeats']} armed)")
        modes = ", ".join(f"{k} {x:.1f} s" for k, x in d["modes"]["seconds"].items())
        lines.append(f"modes: {modes}")
        lines.append("mode timeline: " + ", ".join(
            f"{s['mode']} {s['t0_s']:.1f}-{s['t1_s']:.1f} s" for s in d["modes"]["timeline"]))
        lines.append("armed: " + (", ".join(
            f"{s['t0_s']:.1f}-{s['t1_s']:.1f} s" + (" (log ends armed)" if s.get("open_end")
                                                   else "")
            for s in d["armed_intervals"]) or "never"))
        lines.append("OFFBOARD/GUIDED: " + (", ".join(
            f"{s['mode']} {s['t0_s']:.1f}-{s['t1_s']:.1f} s" for s in d["offboard_segments"])
            or "none"))
        ratio = d["vehicle_clock_ratio"]
        if ratio is not None and abs(ratio - 1.0) > CLOCK_RATIO_TOL:
            lines.append(f"the vehicle's clock ran {ratio:.2f} x the log's (a simulation "
                         "not in real time?): times and rates here are log time")
        if d["heartbeat_silences"]:
            lines.append("no vehicle HEARTBEAT: " + ", ".join(
                f"{s['t0_s']:.1f}-{s['t1_s']:.1f} s" for s in d["heartbeat_silences"]))
    lines.append("link (sysid/compid: received, lost by sequence gaps):")
    lines += [f"  {s['sysid']}/{s['compid']}: {s['received']:,} received, {s['lost']:,} lost "
              f"({s['loss_pct']:.2f} %)" for s in d["sources"]]
    lines.append(f"messages (top {top} of {len(d['counts'])}; count, rate):")
    lines += [f"  {k:32s} {c['count']:8,d} {c['rate_hz'] or 0:9.2f} Hz"
              for k, c in list(d["counts"].items())[:top]]
    return "\n".join(lines)
