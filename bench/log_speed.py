"""Speed of ``smc-log report`` on a one-hour log at 100 Hz telemetry.

Builds the log with :func:`smc_offboard.logs.synthetic.write_flight` (per 10 ms: ATTITUDE,
ATTITUDE_QUATERNION, LOCAL_POSITION_NED, smc-offboard's SMC array; 1 Hz HEARTBEAT), then times
the parse alone (messages/s) and the whole report (figures included). Target: report < 60 s.

    .venv/bin/python bench/log_speed.py [--hours 1.0] [--keep DIR]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from smc_offboard.cli.log import main as smc_log
from smc_offboard.history import COLUMNS
from smc_offboard.logs.reader import read_tlog
from smc_offboard.logs.synthetic import FlightSpec, write_flight

RATE_HZ = 100.0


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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--keep", type=Path, help="write the log and report here")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        d = args.keep or Path(tmp)
        d.mkdir(parents=True, exist_ok=True)
        log = d / "one_hour.tlog"
        t0 = time.perf_counter()
        n = write_flight(log, flight(3600.0 * args.hours), FlightSpec(rate_hz=RATE_HZ))
        t_write = time.perf_counter() - t0
        print(f"built {log.name}: {n:,} messages, {log.stat().st_size / 1e6:.1f} MB, "
              f"{3600 * args.hours:.0f} s at {RATE_HZ:.0f} Hz in {t_write:.1f} s")
        t0 = time.perf_counter()
        raw = read_tlog(log)
        t_parse = time.perf_counter() - t0
        print(f"parse: {raw.messages:,} messages in {t_parse:.1f} s = "
              f"{raw.messages / t_parse:,.0f} messages/s")
        t0 = time.perf_counter()
        rc = smc_log(["report", str(log), "--out", str(d / "report")])
        t_report = time.perf_counter() - t0
        print(f"report (parse, metrics, figures): {t_report:.1f} s, exit {rc} "
              f"(target < 60 s: {'met' if t_report < 60 else 'MISSED'})")


if __name__ == "__main__":
    main()
