"""Companion-computer budget: the CPU per control step of ``smc-offboard`` and the latency from
a telemetry datagram's arrival to the setpoint that answers it, in real time against
``smc-sitl --realtime`` over UDP on loopback, idle and beside busy loops.

    .venv/bin/python bench/companion_budget.py [--seconds 20] [--load 0 2] [--rate 250]
        [--sitl px4-1.13 px4-1.15 ardupilot] [--output rates] [--nice 0] [--rt-priority N]
        [--slice-us US] [--no-figures] [--extra] [--breakdown] [--plain] [--profile 25]
        [--sitl-spin-us 200] [--sitl-rt 10]

Each row is one flight of the default law (sosmc_hw, s1 cut to ``--seconds``, spawned at its
start, no take-off or landing) flown by ``bench/companion_probe.py`` in its own process:
``smc-offboard``'s code unchanged, its SITL (PX4 1.13; ``--sitl px4-1.15`` or ``ardupilot``
with their own vehicle files, ArduCopter's on a UDP ``--out`` link while a GCS process holds its
TCP link) a separate process whose CPU is not counted; the SITL sleeps between plant steps at
SCHED_FIFO 10, standing for an autopilot on its own hardware. ``--load N`` starts N
``python3 -c 'while 1: pass'`` beside the flight and kills them after the row. Measured over
the scored phase (``SMC start`` .. ``SMC end``):

* CPU: user + system time of the offboard process (getrusage) / wall time, and per control
  step; it includes the idle spin between steps and the probes' own few us;
* latency: from the kernel's arrival time of the datagram carrying the newest ATTITUDE /
  LOCAL_POSITION_NED (``SO_TIMESTAMPNS``) to the call of the ``sendto`` of the setpoint
  computed from it; "py" is from the moment that datagram was parsed to the same ``sendto``;
* missed: steps whose latency exceeded one control period, plus telemetry samples no setpoint
  answered (a step that skipped one or more periods of autopilot time).

Goals (issue 24): p99 <= 1 ms and <= 15 % of one core. ``--extra`` adds the rows of what a user
can change (no figures, 100 / 50 Hz, the normal scheduler (``--rt-priority 0``) with and without
nice -10, ATTITUDE_QUATERNION not streamed, the actuator output); ``--breakdown`` one flight
with the loop's parts timed; ``--plain`` a probe-free ``smc-offboard`` process's CPU for
comparison; ``--profile N`` the cProfile of one scored phase (its overhead distorts the timing:
read it for the shares). The machine's load average is printed with each row: other processes
change the figures by tens of per cent.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from smc_offboard.core import params

PROBE = Path(__file__).with_name("companion_probe.py")
#: a Raspberry Pi 4 (Cortex-A72, 1.5-1.8 GHz) against one core of this machine, per core
PI4_SLOWDOWN = 3.0


SITLS = ("px4-1.13", "px4-1.15", "ardupilot")


@dataclass
class Row:
    """One flight's settings."""

    load: int = 0
    #: the SITL's personality: px4-1.13 (the actuator output's), px4-1.15, ardupilot
    sitl: str = "px4-1.13"
    rate: float = 250.0
    output: str = "rates"
    nice: int = 0
    #: smc-offboard's --rt-priority (None: its default, SCHED_FIFO 10 where permitted; 0: the
    #: normal scheduler)
    rt: int | None = None
    #: smc-offboard's --sched-slice-us (None: its default, 0: the kernel's slice)
    slice_us: int | None = None
    figures: bool = True
    drop: list[str] = field(default_factory=list)

    def label(self) -> str:
        bits = [f"load {self.load}", self.output, f"{self.rate:g} Hz"]
        if self.sitl != "px4-1.13":
            bits.insert(0, self.sitl)
        if self.nice:
            bits.append(f"nice {self.nice}")
        if self.rt is not None:
            bits.append(f"FIFO {self.rt}" if self.rt else "normal scheduler")
        if self.slice_us is not None:
            bits.append(f"slice {self.slice_us} us" if self.slice_us else "kernel's slice")
        if not self.figures:
            bits.append("no figures")
        bits += [f"no {m}" for m in self.drop]
        return ", ".join(bits)


def _loadavg() -> str:
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


def fly(row: Row, a: argparse.Namespace, breakdown: bool = False,
        profile: int = 0) -> dict[str, Any]:
    """One row: the busy loops, the probe's flight, the loops killed; its JSON."""
    background = _loadavg()  # before our own loops start
    loops = [subprocess.Popen([sys.executable, "-c", "while 1: pass"])
             for _ in range(row.load)]
    try:
        with tempfile.TemporaryDirectory() as tmp:
            result = Path(tmp) / "row.json"
            cmd = [sys.executable, str(PROBE), "--result", str(result), "--seconds",
                   f"{a.seconds:g}", "--rate", f"{row.rate:g}", "--output", row.output,
                   "--nice", str(row.nice)]
            cmd += [] if row.rt is None else ["--rt-priority", str(row.rt)]
            cmd += (["--autopilot", "ardupilot"] if row.sitl == "ardupilot"
                    else ["--px4-version", row.sitl.removeprefix("px4-")])
            cmd += [] if row.figures else ["--no-figures"]
            if row.slice_us is not None:
                cmd += ["--sched-slice-us", str(row.slice_us)]
            cmd += ["--breakdown"] if breakdown else []
            cmd += ["--profile", str(profile)] if profile else []
            cmd += ["--sitl-spin-us", f"{a.sitl_spin_us:g}", "--sitl-rt", str(a.sitl_rt)]
            for m in row.drop:
                cmd += ["--drop", m]
            done = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                  text=True, check=False)
            if done.returncode != 0 or not result.exists():
                tail = done.stderr.strip().splitlines()[-3:]
                return {"error": " / ".join(tail) or f"exit {done.returncode}",
                        "loadavg": background}
            out: dict[str, Any] = json.loads(result.read_text())
    finally:
        for p in loops:
            p.kill()
            p.wait()
    out["loadavg"] = background
    return out


HEADER = (f"{'row':<50} {'CPU %':>6} {'us/step':>8} {'usr/sys':>9} {'p50 ms':>7} "
          f"{'p99 ms':>7} {'max ms':>7} {'py p50/p99':>11} {'steps':>6} {'missed':>7} "
          f"{'after s':>7}  loadavg")


def line(row: Row, r: dict[str, Any]) -> str:
    if "error" in r:
        return f"{row.label():<50} failed: {r['error']}  (loadavg {r['loadavg']})"
    return (f"{row.label():<50} {r['cpu_pct']:6.1f} {r['cpu_us_per_step']:8.0f} "
            f"{r['user_us_per_step']:4.0f}/{r['sys_us_per_step']:<4.0f} "
            f"{r['lat_p50_ms']:7.3f} {r['lat_p99_ms']:7.3f} {r['lat_max_ms']:7.2f} "
            f"{r['py_p50_ms']:5.2f}/{r['py_p99_ms']:<5.2f} {r['steps']:6d} "
            f"{r['missed']:3d}={r['late']}+{r['skipped']:<3d}{r['after_flight_s']:5.1f}"
            f"  {r['loadavg']}")


def rows_of(a: argparse.Namespace) -> list[Row]:
    rows = [Row(load, sitl, rate, output, nice, rt, slice_us, figures=not a.no_figures)
            for sitl in a.sitl for load in a.load for output in a.output for rate in a.rate
            for nice in a.nice for rt in a.rt_priority for slice_us in a.slice_us]
    if a.extra:
        busy = max(a.load) if a.load else 2
        rows += [Row(busy, figures=False), Row(0, rate=100.0), Row(busy, rate=100.0),
                 Row(0, rate=50.0), Row(busy, nice=-10, rt=0),
                 Row(busy, rt=0), Row(0, slice_us=0), Row(busy, slice_us=0),
                 Row(0, drop=["ATTITUDE_QUATERNION"]),
                 Row(busy, drop=["ATTITUDE_QUATERNION"]), Row(0, output="actuator")]
    return rows


def pi4_notes(flown: list[tuple[Row, dict[str, Any]]]) -> list[str]:
    """The idle rows scaled to a Raspberry Pi 4: an estimate, the CPU-bound parts only (the
    wake-up and the kernel's share of the latency are not scaled)."""
    out = []
    for row, r in flown:
        if row.load or "error" in r:
            continue
        out.append(f"Raspberry Pi 4 estimate (x{PI4_SLOWDOWN:g} per core) for {row.label()}: "
                   f"{r['cpu_pct'] * PI4_SLOWDOWN:.0f} % of one core, "
                   f"{r['cpu_us_per_step'] * PI4_SLOWDOWN / 1e3:.2f} ms CPU per step; parse to "
                   f"sendto p50 {r['py_p50_ms'] * PI4_SLOWDOWN:.2f} ms, "
                   f"p99 {r['py_p99_ms'] * PI4_SLOWDOWN:.2f} ms")
    return out


def breakdown_table(r: dict[str, Any]) -> str:
    parts = r.get("parts_us_per_step")
    if not parts:
        return f"breakdown failed: {r.get('error')}"
    out = [f"where a control step's CPU goes (thread CPU, us per step; timers add their own; "
           f"total {r['cpu_us_per_step']:.0f} us/step of which user {r['user_us_per_step']:.0f}, "
           f"system {r['sys_us_per_step']:.0f}; loadavg {r['loadavg']}):"]
    out += [f"  {k:<48} {v:8.1f}" for k, v in parts.items()]
    return "\n".join(out)


def plain_flight(a: argparse.Namespace) -> float:
    """CPU seconds of a plain ``smc-offboard`` process (no probes) flying the same flight, by
    wait4 (its SITL is a separate process, not its child)."""
    with tempfile.TemporaryDirectory() as tmp, socket.socket(socket.AF_INET,
                                                             socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
        probe.close()  # a free port, for the offboard to bind
        sc = Path(tmp) / "s1.yaml"
        d = yaml.safe_load(params.scenario_path("s1").read_text())
        d["duration_s"] = a.seconds
        sc.write_text(yaml.safe_dump(d))
        off = subprocess.Popen([sys.executable, "-m", "smc_offboard.cli.offboard", "--connect",
                                f"udpin:127.0.0.1:{port}", "--no-takeoff", "--no-land",
                                "--quiet", "--no-figures", "--output", "rates", "--scenario",
                                str(sc), "--out", str(Path(tmp) / "out")],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        sitl = subprocess.Popen([sys.executable, "-m", "smc_sitl.cli", "--realtime", "--quiet",
                                 "--spawn", "scenario", "--scenario", str(sc), "--px4-version",
                                 "1.13", "--gcs-port", "0", "--api-port", "0", "--gcs-remote",
                                 "127.0.0.1:9", "--api-remote", f"127.0.0.1:{port}",
                                 "--spin-us", f"{a.sitl_spin_us:g}", "--rt-priority",
                                 str(a.sitl_rt)],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            _pid, status, ru = os.wait4(off.pid, 0)
            off.returncode = os.waitstatus_to_exitcode(status)
        finally:
            sitl.terminate()
            sitl.wait(10)
    if off.returncode != 0:
        raise SystemExit(f"plain smc-offboard exited {off.returncode}")
    return float(ru.ru_utime + ru.ru_stime)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=20.0, help="scored phase of each flight")
    p.add_argument("--load", type=int, nargs="+", default=[0, 2],
                   help="busy loops beside the flight, one row each (default: 0 2)")
    p.add_argument("--sitl", nargs="+", choices=SITLS, default=[SITLS[0]],
                   help="the SITL personalities flown (default: %(default)s; px4-1.15 and "
                        "ardupilot fly their own vehicle files and the rates output)")
    p.add_argument("--rate", type=float, nargs="+", default=[250.0])
    p.add_argument("--output", nargs="+", default=["rates"],
                   choices=("rates", "attitude", "actuator"))
    p.add_argument("--nice", type=int, nargs="+", default=[0])
    p.add_argument("--rt-priority", type=int, nargs="+", default=[None], metavar="N",
                   help="smc-offboard's --rt-priority per row (default: its own, SCHED_FIFO 10 "
                        "where permitted; 0: the normal scheduler)")
    p.add_argument("--slice-us", type=int, nargs="+", default=[None], metavar="US",
                   help="smc-offboard's --sched-slice-us per row (0: the kernel's slice; "
                        "default: smc-offboard's own)")
    p.add_argument("--no-figures", action="store_true", help="the base rows without figures")
    p.add_argument("--extra", action="store_true", help="add the rows of what a user can change")
    p.add_argument("--breakdown", action="store_true", help="one more flight, its parts timed")
    p.add_argument("--profile", type=int, default=0, metavar="N",
                   help="one more flight under cProfile, its top N functions")
    p.add_argument("--plain", action="store_true",
                   help="one more flight of a plain smc-offboard process: its CPU by wait4")
    p.add_argument("--sitl-spin-us", type=float, default=200.0,
                   help="the SITL's --spin-us: it sleeps until this long before each plant step "
                        "(default: %(default)g; 1000 = its own default, never sleeping)")
    p.add_argument("--sitl-rt", type=int, default=10, metavar="N",
                   help="the SITL's --rt-priority (SCHED_FIFO N; 0: the normal scheduler) "
                        "(default: %(default)s): it stands for an autopilot on its own "
                        "hardware, so that the busy loops delay the offboard, not the telemetry")
    a = p.parse_args()
    if a.seconds < 2.0 or min(a.load, default=0) < 0:
        p.error("--seconds must be >= 2 and --load >= 0")
    print(f"{os.cpu_count()} CPUs, {a.seconds:g} s scored phase per flight, sosmc_hw, "
          f"SITL {'/'.join(a.sitl)} in real time (--spin-us {a.sitl_spin_us:g}, "
          f"SCHED_FIFO {a.sitl_rt}); "
          f"goals: p99 <= 1 ms, <= 15 % of a core")
    print(HEADER)
    flown = []
    for row in rows_of(a):
        r = fly(row, a)
        flown.append((row, r))
        print(line(row, r), flush=True)
    print("latency: the datagram's arrival (kernel time) -> the sendto of the setpoint answering "
          "it; py: parsed -> sendto;\nmissed = late (latency > one period) + skipped (telemetry "
          "samples never answered); after s: from the scored phase's end to exit (metrics, "
          "history, figures)")
    for note in pi4_notes(flown):
        print(note)
    if a.breakdown:
        print(breakdown_table(fly(Row(0), a, breakdown=True)))
    if a.plain:
        probed = fly(Row(0, figures=False), a).get("self_total_cpu_s", float("nan"))
        plain = plain_flight(a)
        print(f"the probes' cost, whole process from start to exit, no figures: with the probes "
              f"{probed:.2f} s CPU, plain smc-offboard {plain:.2f} s (loadavg {_loadavg()})")
    if a.profile:
        r = fly(Row(0), a, profile=a.profile)
        print(r.get("profile", f"profile failed: {r.get('error')}"))


if __name__ == "__main__":
    main()
