"""From a read log to the paper's metrics and figures, and a statement of what could not be done.

Where the metrics come from, in order of preference:

1. smc-offboard's SMC arrays (phase ``scenario``): the controller's own samples, so the numbers
   equal the live run's (``compute_metrics`` on the same rows, stored as float32);
2. otherwise the longest OFFBOARD / GUIDED segment of the vehicle's telemetry against the
   position setpoints in the log (POSITION_TARGET_LOCAL_NED reported by the vehicle, else the
   SET_POSITION_TARGET_LOCAL_NED sent to it), over the samples where both are known; command
   metrics (chattering, thrust, saturation) need the SMC arrays and are ``null``.

Without an OFFBOARD segment, a log with POSITION_TARGET_LOCAL_NED still gets ``setpoint_error``
(RMSE / IAE per axis over the armed intervals, on the samples where that axis' setpoint is
finite: PX4 leaves an axis NaN while it is velocity-controlled).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from smc_offboard.analysis.metrics import OUTPUTS, compute_metrics
from smc_offboard.logs import formats, segments, tracks
from smc_offboard.logs.dataflash import NotDataFlash, read_dataflash
from smc_offboard.logs.progress import Progress
from smc_offboard.logs.reader import RawLog, read_tlog
from smc_offboard.logs.shadow import read_shadow
from smc_offboard.logs.summary import Structure, structure, summarize
from smc_offboard.logs.tlog_batch import read_tlog_batch
from smc_offboard.logs.tracks import History, SmcRun, Telemetry
from smc_offboard.logs.ulog import NotAULog, read_ulog
from smc_offboard.wire.log_schema import START_PREFIX

NO_OFFBOARD = ("no OFFBOARD segment: tracking metrics need smc-offboard's SMC arrays or "
               "an OFFBOARD / GUIDED segment with position setpoints")
SETPOINT_INSTEAD = "; the setpoint error over the armed intervals ({source}) is reported instead"
NO_COMMANDS = "no thrust/torque commands in the log (they come from smc-offboard's SMC arrays)"
_COMMAND_KEYS = ("chattering", "thrust_n", "saturated_fraction")
#: Where each format keeps the vehicle's position setpoints.
SETPOINT_SOURCES = {"ulog": "vehicle_local_position_setpoint / trajectory_setpoint",
                    "dataflash": "PSCN/PSCE/PSCD"}

EXIT_OK, EXIT_PARTIAL, EXIT_UNREADABLE = 0, 1, 2


class Unreadable(Exception):
    """Nothing in the file can be reported (missing, empty, not MAVLink)."""


@dataclass
class Evaluation:
    raw: RawLog
    structure: Structure
    scenario: str
    controller: str
    smc: SmcRun | None = None
    telemetry: Telemetry | None = None
    #: The history the metrics were computed on (log time for telemetry, scenario time for SMC).
    history: History | None = None
    metrics: dict[str, Any] | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    computed: list[str] = field(default_factory=list)
    not_computed: dict[str, str] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)
    #: The scored phase began but did not complete (no ``SMC end``): a partial report.
    incomplete: bool = False
    #: ``smc-offboard --shadow``: the go / no-go and the law's and autopilot's columns
    #: (:mod:`~smc_offboard.logs.shadow`), None for any other log
    shadow: dict[str, Any] | None = None

    def problem(self, key: str | None, text: str) -> None:
        """Say a problem once; ``key`` also records it under ``not_computed``."""
        if key is not None:
            self.not_computed.setdefault(key, text)
        if text not in self.problems:
            self.problems.append(text)

    @property
    def exit_code(self) -> int:
        ok = self.metrics is not None and self.raw.stopped is None and not self.incomplete
        return EXIT_OK if ok else EXIT_PARTIAL


def load(path: Path, progress: Progress | None = None) -> RawLog:
    """Read a log of any format (chosen by its content, see :mod:`formats`), or raise
    :class:`Unreadable` with a one-line reason."""
    if not path.is_file():
        raise Unreadable(f"{path}: no such file")
    if path.stat().st_size == 0:
        raise Unreadable(f"{path}: empty file (0 bytes)")
    kind = formats.sniff(path)
    try:
        if kind == "ulog":
            return read_ulog(path, progress)
        if kind == "dataflash":
            return read_dataflash(path, progress)
    except (NotAULog, NotDataFlash) as exc:
        raise Unreadable(f"{path}: {exc}") from exc
    raw = read_tlog_batch(path, progress) or read_tlog(path, progress)
    if raw.messages == 0:
        why = f"; {raw.stopped}" if raw.stopped else ""
        raise Unreadable(f"{path}: {formats.not_these(path)}no MAVLink message found "
                         f"({raw.bad_data} BAD_DATA fragments, {raw.unknown} of unknown id)"
                         f"{why}: not a tlog?")
    return raw


def nan_to_none(x: Any) -> Any:
    """JSON has no NaN: non-finite floats become null."""
    if isinstance(x, dict):
        return {k: nan_to_none(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [nan_to_none(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def evaluate(path: Path, progress: Progress | None = None) -> Evaluation:
    raw = load(path, progress)
    st = structure(raw)
    ev = Evaluation(raw, st, path.stem, "unknown")
    ev.computed.append("summary")
    if raw.stopped:
        ev.problem(None, f"reading stopped: {raw.stopped}; reporting the part before it")
    if raw.bad_data:
        ev.problem(None, f"{raw.bad_data} BAD_DATA fragments ({raw.bad_data_bytes:,} corrupted "
                         "bytes) skipped")
    if raw.corrupt:
        ev.problem(None, f"{raw.corrupt}; reporting what was read around it")
    if raw.bad_timestamps and raw.format == "tlog":
        ev.problem(None, f"{raw.bad_timestamps} implausible tlog timestamps replaced by the "
                         "previous one")
    elif raw.bad_timestamps:
        ev.problem(None, f"{raw.bad_timestamps} records with implausible timestamps dropped "
                         "(corrupted data)")
    v = st.vehicle
    if v is None:
        state = raw.names.get("heartbeat", "vehicle HEARTBEAT")
        ev.problem("mode_timeline", f"no {state}: modes, armed intervals and OFFBOARD "
                                    "segments unknown")
    else:
        ev.computed += ["mode_timeline", "armed_intervals"]
        if not v.is_multicopter:
            ev.problem("metrics", f"vehicle {v.sysid}/{v.compid} is a {v.type_name} "
                                  f"(MAV_TYPE {v.type}), not a multicopter: the paper's metrics "
                                  "do not apply; trajectory and modes only")
        ev.controller = f"{v.autopilot_name}"
    ev.smc = tracks.smc_history(raw)
    if ev.smc is not None:
        _from_smc(ev)
    if v is not None:
        ev.telemetry = tracks.telemetry_history(raw, v)
        if ev.telemetry is None:
            ev.problem("trajectory", f"no {raw.names.get('attitude', 'ATTITUDE')} / "
                                     f"{raw.names.get('local_position', 'LOCAL_POSITION_NED')} "
                                     "from the vehicle")
        else:
            ev.computed += ["trajectory", "attitude"]
            if ev.smc is None and v.is_multicopter:
                _from_telemetry(ev)
    ev.shadow = read_shadow(path)
    if ev.shadow is not None:  # a shadow flight: its go / no-go, said by smc-log report
        ev.extra["shadow"] = ev.shadow["summary"]
    return ev


def _from_smc(ev: Evaluation) -> None:
    smc = ev.smc
    assert smc is not None
    phases = segments.scored_phases(ev.raw)
    fields = phases[0].fields if phases else {}
    ev.scenario = fields.get("scenario", ev.scenario)
    ev.controller = fields.get("controller", "unknown")
    ev.history = smc.history
    ev.metrics = compute_metrics(smc.history, ev.scenario, ev.controller)
    ev.metrics["actuator"] = f"mavlink:{fields['output']}" if "output" in fields else ""
    if "rate_hz" in fields:
        ev.metrics["control_rate_hz"] = float(fields["rate_hz"])
    if phases and phases[0].cut is not None:
        ev.problem(None, f"the '{START_PREFIX}' STATUSTEXT was cut at 50 bytes: "
                         f"'{phases[0].cut}' and what followed it are unknown (send it in "
                         "MAVLink 2 chunks: link.statustext_chunks)")
    t = smc.history["t_s"]
    ev.extra["source"] = "SMC arrays"
    ev.extra["segment"] = {"mode": "scored phase", "t0_s": round(smc.t0_s, 3),
                           "t1_s": round(smc.t0_s + float(t[-1] - t[0]), 3)}
    ev.computed += ["metrics", "commands", "sliding_variables"]
    if not phases or not phases[0].ended:
        ev.incomplete = True
        why = f" ({phases[0].aborted})" if phases and phases[0].aborted else ""
        ev.problem(None, f"the scored phase did not end ('SMC end' missing{why}): metrics "
                         f"cover t_s {t[0]:.2f}-{t[-1]:.2f} s")
    if smc.runs > 1:
        ev.problem(None, f"{smc.runs} scored phases in the log: metrics for the first")


def _from_telemetry(ev: Evaluation) -> None:
    tel, st = ev.telemetry, ev.structure
    assert tel is not None
    h = tel.history
    if not st.offboard:
        if tel.setpoints is not None and st.armed:
            ev.problem("metrics", NO_OFFBOARD + SETPOINT_INSTEAD.format(source=tel.setpoints))
            _setpoint_error(ev, [(s.t0_s, s.t1_s) for s in st.armed])
        else:
            ev.problem("metrics", NO_OFFBOARD)
        return
    seg = max(st.offboard, key=lambda s: s.duration_s)
    if tel.setpoints is None:
        wanted = SETPOINT_SOURCES.get(ev.raw.format, "POSITION_TARGET_LOCAL_NED")
        ev.problem("metrics", f"{seg.label} segment {seg.t0_s:.1f}-{seg.t1_s:.1f} s without "
                              "position setpoints: tracking metrics need smc-offboard's SMC "
                              f"arrays or {wanted}")
        return
    known = np.logical_and.reduce([np.isfinite(h[c]) for c in (
        "x", "y", "z", "x_ref", "y_ref", "z_ref")])
    mask = tracks.in_spans(h["t_s"], [(seg.t0_s, seg.t1_s)]) & known
    if mask.sum() < 2:
        ev.problem("metrics", f"{seg.label} segment {seg.t0_s:.1f}-{seg.t1_s:.1f} s: no sample "
                              f"with both a position and a setpoint ({tel.setpoints})")
        return
    sub = tracks.select(h, mask)
    ev.controller = f"{ev.controller} {seg.label}"
    ev.history = sub
    ev.metrics = compute_metrics(sub, ev.scenario, ev.controller)
    ev.metrics["actuator"] = ""
    ev.extra["source"] = tel.setpoints
    ev.extra["segment"] = {"mode": seg.label, "t0_s": round(float(sub["t_s"][0]), 3),
                           "t1_s": round(float(sub["t_s"][-1]), 3)}
    ev.computed.append("metrics")
    if len(st.offboard) > 1:
        ev.problem(None, f"{len(st.offboard)} {seg.label} segments: metrics for the longest, "
                         f"{seg.t0_s:.1f}-{seg.t1_s:.1f} s")
    for k in _COMMAND_KEYS:
        ev.not_computed[k] = NO_COMMANDS
    ev.problem(None, NO_COMMANDS + ": chattering, thrust_n, saturated_fraction are null")
    if not np.any(np.isfinite(sub["psi_ref"])):
        ev.problem("rmse.psi", "no yaw setpoint: psi metrics are null")


def _setpoint_error(ev: Evaluation, spans: list[tuple[float, float]]) -> None:
    """Per-axis RMSE / IAE over the armed intervals, from runs of finite samples."""
    tel = ev.telemetry
    assert tel is not None
    h = tel.history
    errs = {"x": h["x"] - h["x_ref"], "y": h["y"] - h["y_ref"], "z": h["z"] - h["z_ref"],
            "psi": h["psi"] - h["psi_ref"]}
    out: dict[str, Any] = {"source": tel.setpoints, "over": "armed intervals", "rmse": {},
                           "iae": {}, "duration_s": {}}
    armed = tracks.in_spans(h["t_s"], spans)
    for k in OUTPUTS:
        ok = armed & np.isfinite(errs[k])
        sq = iae = dur = 0.0
        for run in _runs(ok):
            m = compute_metrics(tracks.select(h, run), ev.scenario, ev.controller)
            sq += m["rmse"][k] ** 2 * m["duration_s"]
            iae += m["iae"][k]
            dur += m["duration_s"]
        out["rmse"][k] = math.sqrt(sq / dur) if dur > 0 else None
        out["iae"][k] = iae if dur > 0 else None
        out["duration_s"][k] = dur
    ev.extra["setpoint_error"] = out
    ev.computed.append("setpoint_error")


def _runs(ok: np.ndarray) -> list[np.ndarray]:
    """Index arrays of the runs of at least two consecutive True samples."""
    idx = np.flatnonzero(ok)
    if not len(idx):
        return []
    parts = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
    return [p for p in parts if len(p) >= 2]


def result(ev: Evaluation, figures: list[str] | None = None) -> dict[str, Any]:
    """The ``--json`` object: the metrics (when computed) plus what was and was not done."""
    summ = summarize(ev.raw, ev.structure)
    out: dict[str, Any] = dict(ev.metrics or {})
    out.update(ev.extra)
    out.update({
        "log": str(ev.raw.path), "log_format": ev.raw.format, "firmware": ev.raw.firmware,
        "log_duration_s": summ["duration_s"],
        "vehicle": summ["vehicle"], "armed_intervals": summ.get("armed_intervals", []),
        "offboard_segments": summ.get("offboard_segments", []),
        "mode_seconds": summ.get("modes", {}).get("seconds", {}),
        "messages": summ["messages"], "bad_data": summ["bad_data"],
        "computed": ev.computed + (["figures"] if figures else []),
        "not_computed": ev.not_computed, "read_error": ev.raw.stopped,
    })
    if ev.telemetry is not None:
        out["telemetry"] = {"time_base": ev.telemetry.base,
                            "samples": len(ev.telemetry.history["t_s"]),
                            "setpoints": ev.telemetry.setpoints}
    if figures is not None:
        out["figures"] = figures
    return nan_to_none(out)
