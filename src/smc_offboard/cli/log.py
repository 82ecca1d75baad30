"""``smc-log``: flight logs (.tlog, PX4 .ulg, ArduPilot .bin) to the paper's metrics, control
quality and figures.

    smc-log report LOG --out DIR [--json] [--html]  # metrics.json, figures, summary.txt
    smc-log compare A B ... --out DIR               # table.md (a row per log), overlaid figures
    smc-log summary LOG [--json]                    # counts, rates, link loss, modes, duration
    smc-log estimate LOG [LOG ...] [--json] [--segment offboard|armed|all] [--replay-out F]
                                                    # estimate vs SIH / SITL ground truth
    smc-log identify LOG [--mass-kg M] [--vehicle BASE] --out DIR
                                                    # vehicle.yaml, conditions.yaml from a flight

Exit codes: 0 everything computed, 1 a report of the readable part but no tracking metrics or
reading stopped early, 2 usage error or nothing readable. Problems go to stderr, one line each.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from pathlib import Path
from typing import Any

from smc_offboard.analysis.report import metrics_table
from smc_offboard.logs.compare import quality_table
from smc_offboard.logs.estimate_logs import (
    SEGMENTS,
    NoGroundTruth,
    NoWindow,
    estimate_report,
    read_inputs,
    write_replay,
)
from smc_offboard.logs.evaluate import (
    EXIT_OK,
    EXIT_PARTIAL,
    EXIT_UNREADABLE,
    Evaluation,
    Unreadable,
    evaluate,
    load,
    nan_to_none,
)
from smc_offboard.logs.figures import add_quality, paper_figures, paper_runs, write_report
from smc_offboard.logs.html import write_html
from smc_offboard.logs.progress import Reporter
from smc_offboard.logs.summary import format_summary, structure, summarize

PROG = "smc-log"
_NAN = re.compile(r"\bnan( %|\.\.nan)?(?= \|)")  # not computed: a dash in the table


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0],
                                     epilog="exit codes: 0 ok, 1 partial (no tracking metrics "
                                            "or reading stopped early), 2 usage / unreadable")
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser("report", help="metrics and figures of one log",
                         description="Metrics, control quality and figures of one log (.tlog, "
                                     ".ulg or .bin, chosen by content).")
    rep.add_argument("log", type=Path, metavar="LOG", help=".tlog, .ulg or .bin (by content)")
    rep.add_argument("--out", type=Path, required=True, help="output directory")
    rep.add_argument("--json", action="store_true", help="print the metrics JSON last on stdout")
    rep.add_argument("--html", action="store_true",
                     help="also write DIR/report.html (self-contained, figures inlined)")
    cmp_ = sub.add_parser("compare", help="a metrics table and overlaid figures of several logs",
                          description="Several logs side by side: table.md, quality.md, "
                                      "metrics.json and overlaid figures.")
    cmp_.add_argument("logs", type=Path, nargs="+", metavar="LOG")
    cmp_.add_argument("--out", type=Path, required=True, help="output directory")
    summ = sub.add_parser("summary", help="message counts and rates, link loss, modes, duration",
                          description="What a log holds: message counts and rates, link loss, "
                                      "vehicle, modes, armed intervals, duration.")
    summ.add_argument("log", type=Path, metavar="LOG")
    summ.add_argument("--json", action="store_true", help="print the summary as JSON instead")
    est = sub.add_parser("estimate", help="the autopilot's estimate against the simulator's "
                                          "ground truth, as EstimateConditions values",
                         description="Error of the state estimate against PX4 SIH's or "
                                     "ArduPilot SITL's ground truth, per ENU / FLU axis, and "
                                     "the EstimateConditions values that reproduce it.")
    est.add_argument("logs", type=Path, nargs="+", metavar="LOG", help=".ulg or .bin")
    est.add_argument("--segment", choices=SEGMENTS, default="offboard",
                     help="longest OFFBOARD / GUIDED segment (default), longest armed "
                          "interval, or the whole log; the first two while airborne")
    est.add_argument("--json", action="store_true",
                     help='print one JSON object last: {"logs": [one per log]}')
    est.add_argument("--replay-out", type=Path, metavar="FILE",
                     help="also write the flight's estimate - truth as a replay series "
                          "(.csv or .csv.gz) for a conditions file's estimate.replay; one LOG")
    idn = sub.add_parser("identify", help="a vehicle file from the log's flight",
                         description="Hover fraction, thrust curve, torque effectiveness, "
                                     "actuator lag, damping and drag from where the vehicle "
                                     "flies; DIR/vehicle.yaml, conditions.yaml, "
                                     "identification.md and fit figures.")
    idn.add_argument("log", type=Path, metavar="LOG", help=".tlog, .ulg or .bin (by content)")
    idn.add_argument("--mass-kg", type=float, metavar="M",
                     help="the vehicle's mass (default: the log's SIH_MASS, else the base file's)")
    idn.add_argument("--vehicle", metavar="NAME|FILE",
                     help="base vehicle file for what the log cannot give (default: the Pelican)")
    idn.add_argument("--out", type=Path, required=True, help="output directory")
    return parser


def _cmd_identify(args: argparse.Namespace) -> int:
    from smc_offboard.core.params_check import ParamError
    from smc_offboard.identify.report import identify_log
    try:
        res = identify_log(args.log, args.out, args.mass_kg, args.vehicle)
    except ParamError as exc:
        print(f"{PROG}: {exc}", file=sys.stderr)
        return EXIT_UNREADABLE
    for line in res.lines[:-1] if res.code else res.lines:
        print(line)
    if res.code:
        print(f"{PROG}: {res.lines[-1]}", file=sys.stderr)
    return res.code


def _say(ev: Evaluation) -> None:
    for line in ev.problems:
        print(f"{PROG}: {ev.raw.path.name}: {line}", file=sys.stderr)
    if "shadow" in ev.extra:  # smc-offboard --shadow: the go / no-go on a line of its own
        print(f"{PROG}: {ev.raw.path.name}: {ev.extra['shadow']['line']}", file=sys.stderr)


def _headline(ev: Evaluation) -> str:
    m = ev.metrics
    if m is None:
        se = ev.extra.get("setpoint_error")
        if se is None:
            return "no tracking metrics"
        r = {k: math.nan if v is None else v for k, v in se["rmse"].items()}
        return (f"no tracking metrics; setpoint error over the armed intervals: RMSE x "
                f"{r['x']:.4g} m, y {r['y']:.4g} m, z {r['z']:.4g} m, psi {r['psi']:.4g} rad "
                f"({se['source']})")
    r = m["rmse"]
    return (f"RMSE x {r['x']:.4g} m, y {r['y']:.4g} m, z {r['z']:.4g} m, psi {r['psi']:.4g} rad "
            f"over {m['duration_s']:.1f} s ({ev.extra.get('source')})")


def _cmd_report(args: argparse.Namespace) -> int:
    rep = Reporter(PROG, args.log.name, args.log.stat().st_size if args.log.is_file() else 0)
    with rep.ticking("reading"):
        ev = evaluate(args.log, rep.bytes_read)
    _say(ev)
    with rep.ticking("working"):
        obj = write_report(ev, args.out, rep.stage)
    if args.html:
        rep.stage("writing report.html")
        write_html(obj, _headline(ev), ev.problems, args.out)
    print(f"{PROG}: {args.log.name}: {_headline(ev)}; wrote {args.out} "
          f"({len(obj['figures'])} figures{', report.html' if args.html else ''})",
          file=sys.stderr)
    if args.json:
        print(json.dumps(obj))
    return ev.exit_code


def _log_label(path: Path, logs: list[Path]) -> str:
    """The file's stem, or parent/stem when another log has the same stem (two flight.tlog)."""
    if sum(1 for p in logs if p.stem == path.stem) > 1:
        return f"{path.parent.name}/{path.stem}"
    return path.stem


def _blank(scenario: str, controller: str) -> dict[str, Any]:
    nan = math.nan
    out: dict[str, Any] = {"scenario": scenario, "controller": controller,
                           "thrust_n": {"min": nan, "max": nan}}
    for k in ("rmse", "iae", "settle_s"):
        out[k] = dict.fromkeys(("x", "y", "z", "psi"), nan)
    out["chattering"] = dict.fromkeys(("thrust", "tau_x", "tau_y", "tau_z"), nan)
    return out


def _cmd_compare(args: argparse.Namespace) -> int:
    rows, runs, notes, codes, quality = [], [], [], [], []
    for path in args.logs:
        try:
            ev = evaluate(path)
        except Unreadable as exc:
            print(f"{PROG}: {exc}", file=sys.stderr)
            rows.append(_blank(f"{path.stem} (unreadable)", ""))
            notes.append(f"- `{path.name}`: {exc}")
            codes.append(EXIT_UNREADABLE)
            continue
        _say(ev)
        codes.append(ev.exit_code)
        name = _log_label(path, args.logs)
        quality.append((name, ev, add_quality(ev).result))
        label = name if ev.scenario == path.stem else f"{name} / {ev.scenario}"
        row = dict(ev.metrics) if ev.metrics is not None else _blank(label, ev.controller)
        row["scenario"] = label
        rows.append(row)
        notes += [f"- `{path.name}`: {p}" for p in ev.problems]
        h = ev.history if ev.history is not None else next(iter(
            [r[1] for r in paper_runs(ev)]), None)
        if h is not None:
            runs.append((_log_label(path, args.logs), {**h, "t_s": h["t_s"] - h["t_s"][0]}))
    if all(c == EXIT_UNREADABLE for c in codes):
        return EXIT_UNREADABLE
    args.out.mkdir(parents=True, exist_ok=True)
    table = _NAN.sub("—", metrics_table(rows)) + ("\n" + "\n".join(notes) + "\n" if notes
                                                   else "")
    (args.out / "quality.md").write_text(quality_table(quality))
    (args.out / "table.md").write_text(table)
    for row, (_, _, q) in zip([r for r, c in zip(rows, codes) if c != EXIT_UNREADABLE],
                              quality):
        row["quality"] = q
    (args.out / "metrics.json").write_text(json.dumps(nan_to_none(rows), indent=2) + "\n")
    if runs:
        paper_figures(runs, args.out, "log comparison")
    print(table)
    return EXIT_OK if all(c == EXIT_OK for c in codes) else EXIT_PARTIAL


def _cmd_summary(args: argparse.Namespace) -> int:
    raw = load(args.log)
    d = summarize(raw, structure(raw))
    print(json.dumps(d) if args.json else format_summary(d))
    if raw.stopped:
        print(f"{PROG}: {args.log.name}: reading stopped: {raw.stopped}", file=sys.stderr)
        return EXIT_PARTIAL
    return EXIT_OK


_UNITS = {"pos": ("m", 1e3, "mm"), "vel": ("m/s", 1e3, "mm/s"), "att": ("rad", 1e3, "mrad"),
          "rate": ("rad/s", 1e3, "mrad/s")}


def format_estimate(r: dict[str, Any]) -> str:
    """The text of ``smc-log estimate`` for one log."""
    w = r["window_s"]
    lines = [f"{Path(r['log']).name}: {r['segment']} window {w[0]:.1f}-{w[1]:.1f} s "
             f"({w[1] - w[0]:.1f} s), {r['firmware']}"]
    for q, d in r["axes"].items():
        unit, k, shown = _UNITS[q]
        lines.append(f"  {q} ({d['source']}, every {d['dt_s'] * 1e3:.1f} ms), {shown}:")
        for ax, a in d.items():
            if isinstance(a, dict):
                lines.append(f"    {ax:5s} mean {a['mean'] * k:9.2f}  std {a['std'] * k:8.2f}  "
                             f"rms {a['rms'] * k:8.2f}  tau {a['tau_s']:5.2f} s  "
                             f"white {a['white'] * k:7.2f}")
    inc = r.get("inconsistency")
    if inc is not None:
        lines.append(f"  inconsistency v_est - d(p_est)/dt ({inc['source']}, every "
                     f"{inc['dt_s'] * 1e3:.1f} ms), mm/s; std after a "
                     f"{inc['moving_average_s']:.2f} s moving average of both:")
        for ax, mu, sd in zip("xyz", r["inconsistency_mean_m_s"], r["inconsistency_std_m_s"]):
            lines.append(f"    {ax:5s} mean {mu * 1e3:9.2f}  std {sd * 1e3:8.2f}")
    g = r["ground"]
    if g is not None:
        lines.append(f"  z origin offset on the ground {g['z_origin_offset_m']:+.3f} m "
                     f"(t {g['span_s'][0]:.1f}-{g['span_s'][1]:.1f} s)")
    if r["gps"] is not None:
        lines.append(f"  GPS {r['gps']['rate_hz']:.2f} Hz ({r['gps']['source']})")
    for q, why in r["not_measured"].items():
        lines.append(f"  {q}: not measured ({why})")
    lines.append("  estimate conditions:")
    for key, v in r["conditions"]["estimate"].items():
        val = (f"{v:.3g}" if isinstance(v, float)
               else "[" + ", ".join(f"{x:.3g}" for x in v) + "]")
        lines.append(f"    {key}: {val}")
    return "\n".join(lines)


def _cmd_estimate(args: argparse.Namespace) -> int:
    if args.replay_out is not None and len(args.logs) != 1:
        print(f"{PROG}: --replay-out writes one flight's series: give one LOG, not "
              f"{len(args.logs)}", file=sys.stderr)
        return EXIT_UNREADABLE
    results, codes = [], []
    for path in args.logs:
        try:
            inputs = read_inputs(path)
            r = estimate_report(inputs, args.segment)
            if args.replay_out is not None:
                write_replay(inputs, args.replay_out)
        except (Unreadable, NoGroundTruth, NoWindow) as exc:
            print(f"{PROG}: {exc}", file=sys.stderr)
            codes.append(EXIT_UNREADABLE)
            continue
        except OSError as exc:
            print(f"{PROG}: --replay-out {args.replay_out}: {exc.strerror or exc}",
                  file=sys.stderr)
            codes.append(EXIT_UNREADABLE)
            continue
        print(format_estimate(r))
        if args.replay_out is not None:
            print(f"  replay series: {args.replay_out}")
        results.append(r)
        codes.append(EXIT_OK)
    if args.json:
        print(json.dumps(nan_to_none({"logs": results})))
    return max(codes)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help is 0, a usage error 2
        return int(exc.code or 0)
    try:
        return {"report": _cmd_report, "compare": _cmd_compare,
                "summary": _cmd_summary, "estimate": _cmd_estimate,
                "identify": _cmd_identify}[args.command](args)
    except Unreadable as exc:
        print(f"{PROG}: {exc}", file=sys.stderr)
        return EXIT_UNREADABLE
    except OSError as exc:
        print(f"{PROG}: {exc}", file=sys.stderr)
        return EXIT_UNREADABLE
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130


def entry() -> None:
    sys.exit(main())
