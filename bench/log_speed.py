"""Speed of ``smc-log report`` on a one-hour 100 Hz tlog and on a 100 MB ULog.

The tlog is built with :func:`smc_offboard.logs.synthetic.write_flight` (per 10 ms: ATTITUDE,
ATTITUDE_QUATERNION, LOCAL_POSITION_NED, smc-offboard's SMC array; 1 Hz HEARTBEAT); the ULog
with :mod:`smc_offboard.logs.synthetic_ulog` (PX4's state, setpoint, command and motor topics
at 100 Hz plus sensor_combined, the 18 s flight repeated until the file is large enough).
Prints the parse alone (batch and scalar tlog readers) and the whole report (figures and
report.html included). Targets: tlog report < 20 s, ULog report < 30 s.

    .venv/bin/python bench/log_speed.py [--hours 1.0] [--ulog-mb 100] [--keep DIR] [--scalar]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from smc_offboard.cli.log import main as smc_log
from smc_offboard.core.history import COLUMNS
from smc_offboard.logs import synthetic_ulog as su
from smc_offboard.logs.reader import read_tlog
from smc_offboard.logs.synthetic import FlightSpec, write_flight
from smc_offboard.logs.tlog_batch import read_tlog_batch

RATE_HZ = 100.0
TLOG_TARGET_S, ULOG_TARGET_S = 20.0, 30.0


def flight(duration_s: float) -> dict[str, np.ndarray]:
    """A helix with small tracking errors and a chattering thrust."""
    t = np.arange(0.0, duration_s, 1.0 / RATE_HZ)
    h = {c: np.zeros_like(t) for c in COLUMNS}
    w = 2 * np.pi / 60.0
    h.update(t_s=t, x_ref=np.cos(w * t), y_ref=np.sin(w * t), z_ref=1.0 + 0.01 * t,
             psi_ref=0.1 * np.sin(w * t))
    for c in ("x", "y", "z", "psi"):
        h[c] = h[f"{c}_ref"] + 0.01 * np.sin(7.0 * t + len(c))
    h["thrust_n"] = 10.0 + 0.1 * np.sign(np.sin(50.0 * t))
    return h


def big_ulog(path: Path, megabytes: float) -> int:
    """The synthetic PX4 flight, repeated back to back until the file has ``megabytes``."""
    w = su.ULogWriter(path, su.START_US)
    w.info("sys_name", "PX4")
    w.info("ver_hw", "SYNTHETIC")
    for name in su.TOPICS:
        w.topic(name)
    block = su.flight_rows(w, su.START_US)
    n = len(block["vehicle_attitude"])
    sensors = np.zeros(2 * n, dtype=w.dtype("sensor_combined"))  # 200 Hz, as PX4 logs it
    sensors["timestamp"] = su.START_US + np.arange(2 * n) * 5_000
    block["sensor_combined"] = sensors
    span_us = int(su.END_S * 1e6)
    k = 0
    while path.stat().st_size < megabytes * 1e6:
        shifted = {}
        for name, rows in block.items():
            r = rows.copy()
            r["timestamp"] = r["timestamp"] + np.uint64(k * span_us)
            shifted[name] = r
        for name, rows in shifted.items():  # topic by topic: PX4's logger interleaves, but
            w.data(name, rows)              # the reader does not care and this is faster
        w.f.flush()
        k += 1
    w.close()
    return k


def timed(argv: list[str]) -> tuple[float, float, int]:
    """(wall s, CPU s of this process, exit code): the CPU time is what a quiet machine's wall
    time would be; on a shared, loaded one the wall time is longer."""
    t0, c0 = time.perf_counter(), time.process_time()
    rc = smc_log(argv)
    return time.perf_counter() - t0, time.process_time() - c0, rc


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--ulog-mb", type=float, default=100.0)
    ap.add_argument("--keep", type=Path, help="write the logs and reports here")
    ap.add_argument("--scalar", action="store_true", help="also time the scalar tlog reader")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        d = args.keep or Path(tmp)
        d.mkdir(parents=True, exist_ok=True)
        log = d / "one_hour.tlog"
        t0 = time.perf_counter()
        n = write_flight(log, flight(3600.0 * args.hours), FlightSpec(rate_hz=RATE_HZ))
        print(f"built {log.name}: {n:,} messages, {log.stat().st_size / 1e6:.1f} MB, "
              f"{3600 * args.hours:.0f} s at {RATE_HZ:.0f} Hz in {time.perf_counter() - t0:.1f} s")
        t0 = time.perf_counter()
        raw = read_tlog_batch(log)
        t_parse = time.perf_counter() - t0  # wall
        assert raw is not None
        print(f"parse (batch): {raw.messages:,} messages in {t_parse:.1f} s = "
              f"{raw.messages / t_parse:,.0f} messages/s")
        if args.scalar:
            t0 = time.perf_counter()
            read_tlog(log)
            t_scalar = time.perf_counter() - t0
            print(f"parse (scalar, pymavlink per message): {t_scalar:.1f} s")
        t_report, cpu, rc = timed(["report", str(log), "--out", str(d / "tlog-report"),
                                   "--html"])
        print(f"tlog report (parse, metrics, quality, figures, html): {t_report:.1f} s "
              f"({cpu:.1f} s CPU), exit {rc} (target < {TLOG_TARGET_S:g} s: "
              f"{'met' if t_report < TLOG_TARGET_S else 'MISSED'})")
        ulg = d / "big.ulg"
        t0 = time.perf_counter()
        k = big_ulog(ulg, args.ulog_mb)
        print(f"built {ulg.name}: {ulg.stat().st_size / 1e6:.1f} MB ({k} x {su.END_S:g} s) in "
              f"{time.perf_counter() - t0:.1f} s")
        t_ulog, cpu, rc = timed(["report", str(ulg), "--out", str(d / "ulog-report"), "--html"])
        print(f"ULog report: {t_ulog:.1f} s ({cpu:.1f} s CPU), exit {rc} (target < "
              f"{ULOG_TARGET_S:g} s: "
              f"{'met' if t_ulog < ULOG_TARGET_S else 'MISSED'})")


if __name__ == "__main__":
    main()
