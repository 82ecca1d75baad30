"""The figures and files of ``smc-log report``: the paper's figures (via
:mod:`smc_offboard.analysis.plots`) plus the flight's mode timeline, attitude and outputs, and
the control-quality figures (:mod:`smc_offboard.logs.quality_figures`)."""

from __future__ import annotations

import json
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from smc_offboard.analysis import plots
from smc_offboard.core.history import save_npz
from smc_offboard.logs import quality_figures, tracks
from smc_offboard.logs.evaluate import Evaluation, result
from smc_offboard.logs.quality import Quality, analyse
from smc_offboard.logs.shadow import shadow_figure, shadow_lines
from smc_offboard.logs.summary import format_summary, summarize

#: Samples drawn per curve at most (every k-th sample; metrics always use all of them).
MAX_PLOT_POINTS = 20_000
_ANGLES = (("phi", r"$\phi$ [rad]"), ("theta", r"$\theta$ [rad]"), ("psi", r"$\psi$ [rad]"))
_RATES = (("p", "p [rad/s]"), ("q", "q [rad/s]"), ("r", "r [rad/s]"))


def paper_runs(ev: Evaluation) -> list[tuple[str, tracks.History]]:
    """Labelled histories for the paper's figures: the SMC arrays and the telemetry lined up on
    the scenario clock, or the whole telemetry of a plain log."""
    if ev.smc is not None:
        runs = [(f"{ev.controller} (SMC arrays)", ev.smc.history)]
        v = ev.structure.vehicle
        tel = None if v is None else tracks.telemetry_history(ev.raw, v, ev.smc.clock_offset_s)
        if tel is not None:
            t, ts = tel.history["t_s"], ev.smc.history["t_s"]
            mask = (t >= ts[0]) & (t <= ts[-1])
            if mask.sum() >= 2:
                runs.append(("telemetry", tracks.select(tel.history, mask)))
        return runs
    if ev.telemetry is not None:
        h = ev.telemetry.history
        if ev.metrics is None and ev.structure.armed:  # errors only where they were scored
            armed = tracks.in_spans(h["t_s"], [(s.t0_s, s.t1_s) for s in ev.structure.armed])
            h = {**h, **{c: np.where(armed, h[c], np.nan)
                         for c in ("x_ref", "y_ref", "z_ref", "psi_ref") if c in h}}
        return [("telemetry", h)]
    return []


def thin(h: tracks.History) -> tracks.History:
    """Every k-th sample, so that at most :data:`MAX_PLOT_POINTS` are drawn."""
    n = len(h["t_s"])
    return h if n <= MAX_PLOT_POINTS else {c: v[::-(-n // MAX_PLOT_POINTS)] for c, v in h.items()}


def _thin_curve(c: plots.Curve) -> plots.Curve:
    k = max(1, -(-len(c[1]) // MAX_PLOT_POINTS))
    return (c[0], c[1][::k], c[2][::k])


def paper_figures(runs: list[tuple[str, tracks.History]], out: Path, title: str) -> list[Path]:
    """:func:`plots.comparison_figures` on thinned histories, without ``controls.png`` when no
    run has commands."""
    with warnings.catch_warnings():  # legends of panels without commands
        warnings.simplefilter("ignore", UserWarning)
        written = plots.comparison_figures([(lab, thin(h)) for lab, h in runs], out, title)
    if not any(np.any(np.isfinite(h["thrust_n"])) for _, h in runs):
        (out / "controls.png").unlink()
        written = [p for p in written if p.name != "controls.png"]
    return written


def attitude_panels(ev: Evaluation) -> list[tuple[str, list[plots.Curve]]]:
    """phi, theta, psi against the autopilot's ATTITUDE_TARGET / yaw setpoints and, for an
    smc-offboard flight, the attitude the SMC wanted (in actuator mode the autopilot reports
    no attitude target); then p, q, r."""
    tel = ev.telemetry
    if tel is None:
        return []
    h = thin(tel.history)
    panels = [(lab, [("telemetry", h["t_s"], h[c]), ("ATTITUDE_TARGET / yaw setpoint",
                                                      h["t_s"], h[f"{c}_ref"])])
              for c, lab in _ANGLES]
    if ev.smc is not None:
        sh = thin(ev.smc.history)
        t_log = ev.smc.t0_s + (sh["t_s"] - sh["t_s"][0])
        for (c, _), (_, curves) in zip(_ANGLES, panels, strict=False):
            curves.append(("SMC reference", t_log, sh[f"{c}_ref"]))
    panels += [(lab, [("telemetry", h["t_s"], h[c])]) for c, lab in _RATES]
    return panels


def _attitude(ev: Evaluation, out: Path) -> Path | None:
    return plots.series_figure(attitude_panels(ev), out / "attitude.png",
                               f"Attitude — {ev.raw.path.name}")


def _outputs(ev: Evaluation, out: Path) -> Path | None:
    raw, v = ev.raw, ev.structure.vehicle
    panels: list[tuple[str, list[plots.Curve]]] = []
    if v is not None:
        servo = raw.series["servo_output"].from_source(v.sysid, v.compid)
        used = [c for c, y in servo.cols.items() if np.any(y > 0)]
        panels.append(("SERVO_OUTPUT_RAW [us]", [(c, servo.t, servo.cols[c]) for c in used]))
        for kind, name in (("actuator_control", "ACTUATOR_CONTROL_TARGET"),
                           ("attitude_target", "ATTITUDE_TARGET")):
            s = raw.series[kind].from_source(v.sysid, v.compid)
            cols = ("roll", "pitch", "yaw", "throttle") if kind == "actuator_control" else (
                "thrust",)
            panels.append((f"{name} (normalised)", [(c, s.t, s.cols[c]) for c in cols]))
    for kind, name in (("set_actuator_control", "SET_ACTUATOR_CONTROL_TARGET"),
                       ("set_attitude_target", "SET_ATTITUDE_TARGET")):
        s = raw.series[kind]
        cols = ("roll", "pitch", "yaw", "throttle") if kind == "set_actuator_control" else (
            "thrust",)
        panels.append((f"{name} (sent, normalised)", [(c, s.t, s.cols[c]) for c in cols]))
    panels = [(lab, [_thin_curve(c) for c in curves]) for lab, curves in panels]
    return plots.series_figure(panels, out / "outputs.png",
                               f"Actuator outputs — {raw.path.name}")


def _timeline(ev: Evaluation, out: Path) -> Path | None:
    st = ev.structure
    if st.vehicle is None:
        return None
    alt = None
    if ev.telemetry is not None:
        h = thin(ev.telemetry.history)
        alt = (h["t_s"], h["z"])
    return plots.mode_timeline_figure([(s.t0_s, s.t1_s, s.label) for s in st.modes],
                                      [(s.t0_s, s.t1_s) for s in st.armed],
                                      out / "mode_timeline.png",
                                      f"Modes and armed intervals — {ev.raw.path.name}", alt)


def add_quality(ev: Evaluation) -> Quality:
    """The control-quality analysis, also under the report's ``quality`` key."""
    q = analyse(ev)
    ev.extra["quality"] = q.result
    if "quality" not in ev.computed:
        ev.computed.append("quality")
    return q


def write_report(ev: Evaluation, out: Path, stage: Callable[[str], None] | None = None) -> dict[
        str, Any]:
    """Figures, ``metrics.json``, ``summary.txt`` and ``history.npz`` into ``out``; returns the
    JSON object written to ``metrics.json``; ``stage(what)`` hears of each step."""
    say = stage or (lambda what: None)
    out.mkdir(parents=True, exist_ok=True)
    say("analysing")
    q = add_quality(ev)
    say("drawing figures")
    written: list[Path] = []
    runs = paper_runs(ev)
    if runs:
        written += paper_figures(runs, out, f"{ev.scenario}, {ev.controller}")
        kept = {} if ev.shadow is None else ev.shadow["columns"]  # a shadow flight's columns
        save_npz(out / "history.npz", {**runs[0][1], **kept}, scenario=ev.scenario,
                 controller=ev.controller, source=runs[0][0])
    name = ev.raw.path.name
    if ev.shadow is not None:
        fig = shadow_figure(ev.shadow["columns"], out / "shadow.png",
                            f"Shadow: the law's would-be commands and the autopilot's — {name}")
        if fig is not None:
            written.append(fig)
    for p in (_timeline(ev, out), _attitude(ev, out), _outputs(ev, out),
              quality_figures.loops_figure(q, out / "loops.png", name),
              quality_figures.psd_figure(q, out / "psd.png", name),
              quality_figures.rates_figure(ev.raw, q, out / "message_rates.png", name)):
        if p is not None:
            written.append(p)
    obj = result(ev, [p.name for p in written])
    (out / "metrics.json").write_text(json.dumps(obj, indent=2) + "\n")
    text = format_summary(summarize(ev.raw, ev.structure))
    if ev.shadow is not None:
        text += "\n\n" + "\n".join(shadow_lines(ev.shadow["summary"]))
    (out / "summary.txt").write_text(text + "\n")
    return obj
