"""One real-time flight of ``smc-offboard`` in this process, with probes around its I/O; the
worker of ``bench/companion_budget.py`` (one table row per run of this script).

    .venv/bin/python bench/companion_probe.py --result row.json [--seconds 20] [--rate 250]
        [--output rates] [--nice 0] [--rt-priority N] [--sched-slice-us US] [--no-figures]
        [--breakdown] [--profile N] [--sitl-spin-us US] [--sitl-rt N] [--drop MSG] [--out DIR]

``smc-offboard`` (``cli.offboard.main``, unchanged) flies ``--connect udpin:127.0.0.1:PORT``
against an ``smc-sitl --realtime --spawn scenario`` child started as soon as the port is bound
(its CPU is its own process's, not counted here). The probes, all outside the flight's code:

* the UDP socket is replaced by a subclass whose ``recvfrom`` is a ``recvmsg`` asking for
  ``SO_TIMESTAMPNS``: the kernel's time of each datagram's arrival on the socket;
* ``link.parse_datagram`` tags every message with that arrival time and the time it was parsed;
* its ``sendto`` notes when it was called; ``MavlinkPort.send`` takes that time for each new
  setpoint (a repeat of the last one is not a control step), with the newest ATTITUDE /
  LOCAL_POSITION_NED it answers;
* ``MavlinkPort.log_only`` sees the ``SMC start`` / ``SMC end`` markers: the scored phase is
  the window measured (CPU: getrusage at both, user + system; profiled with ``--profile``).
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
import io
import json
import os
import pstats
import resource
import socket
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import yaml

from smc_offboard.cli import offboard as offboard_cli
from smc_offboard.core import params
from smc_offboard.offboard.port import MavlinkPort
from smc_offboard.wire import link
from smc_offboard.wire.log_schema import END_TEXT, START_PREFIX

TELEMETRY = ("ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED")
SETPOINTS = ("SET_ATTITUDE_TARGET", "SET_ACTUATOR_CONTROL_TARGET",
             "SET_POSITION_TARGET_LOCAL_NED")
SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)
SCM_TIMESTAMPNS = SO_TIMESTAMPNS
_TIMESPEC = struct.Struct("qq")


class StampedSocket(socket.socket):
    """A UDP socket whose ``recvfrom`` also keeps the kernel's arrival time of the datagram
    (CLOCK_REALTIME ns, ``last_rx_ns``)."""

    last_rx_ns = 0
    #: when the last ``sendto`` was called (CLOCK_REALTIME, perf_counter ns): the moment a
    #: setpoint leaves the offboard's code (a receiver woken with a higher priority may run
    #: before ``sendto`` returns)
    last_tx_ns = 0
    last_tx_perf_ns = 0

    def sendto(self, data: Any, *args: Any) -> int:  # type: ignore[override]
        self.last_tx_ns, self.last_tx_perf_ns = time.time_ns(), time.perf_counter_ns()
        return super().sendto(data, *args)

    def recvfrom(self, bufsize: int, flags: int = 0) -> tuple[bytes, Any]:  # type: ignore[override]
        data, anc, _flags, addr = self.recvmsg(bufsize, socket.CMSG_SPACE(_TIMESPEC.size), flags)
        self.last_rx_ns = time.time_ns()
        for level, kind, raw in anc:
            if level == socket.SOL_SOCKET and kind == SCM_TIMESTAMPNS:
                sec, nsec = _TIMESPEC.unpack(raw[:_TIMESPEC.size])
                self.last_rx_ns = sec * 1_000_000_000 + nsec
        return data, addr


class Probe:
    """What the wrappers saw: one row per control-step setpoint, the scored window's marks."""

    def __init__(self, profile: cProfile.Profile | None) -> None:
        self.sock: StampedSocket | None = None
        self.pending: tuple[int, int, int] | None = None  # kernel ns, parsed ns, boot ms
        self.last_sp: Any = None
        #: (sent realtime ns, sent perf ns, kernel rx ns, parsed ns, autopilot boot ms)
        self.steps: list[tuple[int, int, int, int, int]] = []
        #: getrusage at the scored phase's start and end, and the steps then
        self.usage: list[resource.struct_rusage] = []
        self.marks_perf: list[int] = []
        self.repeats = 0
        self.start_i: int | None = None
        self.end_i: int | None = None
        self.own_ns = 0  # time spent in the probes themselves
        self.profile = profile
        self.parts: Parts | None = None
        #: message types taken out before the flight sees them (as if not streamed)
        self.drop: frozenset[str] = frozenset()

    def tag(self, msgs: list[Any]) -> list[Any]:
        t0 = time.perf_counter_ns()
        rx = self.sock.last_rx_ns if self.sock is not None else 0
        if self.drop and msgs:
            msgs = [m for m in msgs if m.get_type() not in self.drop]
        for m in msgs:
            if m.get_type() in TELEMETRY:
                self.pending = (rx, t0, int(m.time_boot_ms))
        self.own_ns += time.perf_counter_ns() - t0
        return msgs

    def sent(self, msg: Any) -> None:
        t0 = time.perf_counter_ns()
        if msg.get_type() not in SETPOINTS or self.sock is None:
            return
        t_real, t_perf = self.sock.last_tx_ns, self.sock.last_tx_perf_ns
        if msg is self.last_sp:
            self.repeats += 1
        elif self.pending is not None:
            rx, parsed, boot = self.pending
            self.steps.append((t_real, t_perf, rx, parsed, boot))
        self.last_sp = msg
        self.own_ns += time.perf_counter_ns() - t0

    def logged(self, msg: Any) -> None:
        if msg.get_type() != "STATUSTEXT":
            return
        text = msg.text if isinstance(msg.text, str) else msg.text.decode(errors="replace")
        start = text.startswith(START_PREFIX) and self.start_i is None
        if not (start or (text.startswith(END_TEXT) and self.end_i is None)):
            return
        self.usage.append(resource.getrusage(resource.RUSAGE_SELF))
        self.marks_perf.append(time.perf_counter_ns())
        if start:
            self.start_i = len(self.steps)
        else:
            self.end_i = len(self.steps)
        if self.profile is not None:
            (self.profile.enable if start else self.profile.disable)()
        if self.parts is not None:
            self.parts.on = start


def _default_priority() -> None:
    """In the SITL child: the normal scheduler at nice 0 (``--nice`` / ``--fifo`` are the
    offboard's only)."""
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    os.setpriority(os.PRIO_PROCESS, 0, 0)


#: A GCS on ArduCopter's TCP link in its own process, reading and dropping what comes: like
#: ArduPilot SITL, the personality starts when its SERIAL0 (TCP) link has a client; the
#: offboard flies on its UDP ``--out`` link.
_GCS_DRAIN = ("import socket, sys; h, p = sys.argv[1].split(':')[1:]; "
              "s = socket.create_connection((h, int(p))); "
              "exec('while s.recv(65536): pass')")


def install(probe: Probe, sitl_cmd: list[str], children: list[subprocess.Popen[bytes]]) -> None:
    """The probes around ``link.connect`` (which then starts the SITL child, speaking to the
    bound port) and around ``MavlinkPort.send`` / ``log_only``."""
    connect, send, log_only = link.connect, MavlinkPort.send, MavlinkPort.log_only

    def probed_connect(url: str, *a: Any, **kw: Any) -> Any:
        conn = connect(url, *a, **kw)
        old = conn.port
        sock = StampedSocket(old.family, old.type, old.proto, fileno=old.detach())
        sock.setblocking(False)
        sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
        conn.port = probe.sock = sock
        parse = link.parse_datagram
        link.parse_datagram = (  # type: ignore[assignment]
            lambda mav, data, decoded=None: probe.tag(parse(mav, data, decoded)))
        port = sock.getsockname()[1]
        if "ardupilot" not in sitl_cmd:
            children.append(subprocess.Popen(
                [*sitl_cmd, "--api-remote", f"127.0.0.1:{port}"], stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL, preexec_fn=_default_priority))
            return conn
        sitl = subprocess.Popen([*sitl_cmd, "--out", f"udp:127.0.0.1:{port}"],
                                stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                preexec_fn=_default_priority)
        children.append(sitl)
        assert sitl.stdout is not None
        tcp = sitl.stdout.readline().decode().strip()  # tcp:HOST:PORT
        children.append(subprocess.Popen([sys.executable, "-c", _GCS_DRAIN, tcp],
                                         stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL))
        return conn

    def probed_send(self: MavlinkPort, msg: Any) -> None:
        send(self, msg)
        probe.sent(msg)

    def probed_log_only(self: MavlinkPort, msg: Any) -> None:
        probe.logged(msg)
        log_only(self, msg)

    link.connect = probed_connect  # type: ignore[assignment]
    MavlinkPort.send = probed_send  # type: ignore[method-assign]
    MavlinkPort.log_only = probed_log_only  # type: ignore[method-assign]


def _percentile(sorted_v: list[float], q: float) -> float:
    return sorted_v[min(len(sorted_v) - 1, int(q * len(sorted_v)))] if sorted_v else float("nan")


def summarise(probe: Probe, rate: float) -> dict[str, Any]:
    """The scored window's CPU per step, latencies and missed deadlines."""
    if probe.start_i is None or probe.end_i is None:
        raise SystemExit("the scored phase did not start and end")
    steps = probe.steps[probe.start_i:probe.end_i]
    if len(steps) < 10:
        raise SystemExit(f"only {len(steps)} control steps in the scored phase")
    period_ns = 1e9 / rate
    lat = sorted((s[0] - s[2]) / 1e6 for s in steps)  # kernel arrival -> sendto called
    py = sorted((s[1] - s[3]) / 1e6 for s in steps)  # parsed -> sendto called
    gaps = [(b[4] - a[4]) * 1e6 for a, b in zip(steps, steps[1:], strict=False)]
    skipped = sum(max(0, round(g / period_ns) - 1) for g in gaps if g > 1.5 * period_ns)
    late = sum(1 for v in lat if v * 1e6 > period_ns)
    u0, u1 = probe.usage
    user, system = u1.ru_utime - u0.ru_utime, u1.ru_stime - u0.ru_stime
    wall = (probe.marks_perf[1] - probe.marks_perf[0]) / 1e9
    n = len(steps)
    out: dict[str, Any] = {
        "steps": n, "wall_s": wall, "cpu_pct": 100.0 * (user + system) / wall,
        "cpu_us_per_step": (user + system) / n * 1e6, "user_us_per_step": user / n * 1e6,
        "sys_us_per_step": system / n * 1e6, "ctx_voluntary": u1.ru_nvcsw - u0.ru_nvcsw,
        "ctx_involuntary": u1.ru_nivcsw - u0.ru_nivcsw,
        "probe_us_per_step": probe.own_ns / max(1, len(probe.steps)) / 1e3,
        "lat_p50_ms": _percentile(lat, 0.5), "lat_p99_ms": _percentile(lat, 0.99),
        "lat_max_ms": lat[-1], "py_p50_ms": _percentile(py, 0.5),
        "py_p99_ms": _percentile(py, 0.99), "late": late, "skipped": skipped,
        "missed": late + skipped, "repeats": probe.repeats}
    if probe.parts is not None:
        out["parts_us_per_step"] = probe.parts.per_step(n)
    return out


class Parts:
    """CPU time (``thread_time_ns``) inside the flight's functions in the scored phase,
    inclusive; :meth:`per_step` makes them exclusive."""

    def __init__(self) -> None:
        self.on = False
        self.cpu: dict[str, int] = {}
        self.calls: dict[str, int] = {}

    def wrap(self, owner: Any, name: str, label: str) -> None:
        orig = getattr(owner, name)

        def timed(*a: Any, **kw: Any) -> Any:
            if not self.on:
                return orig(*a, **kw)
            t0 = time.thread_time_ns()
            try:
                return orig(*a, **kw)
            finally:
                self.cpu[label] = self.cpu.get(label, 0) + time.thread_time_ns() - t0
                self.calls[label] = self.calls.get(label, 0) + 1

        setattr(owner, name, timed)

    def per_step(self, n: int) -> dict[str, float]:
        c = {k: self.cpu.get(k, 0) / n / 1e3 for k in (
            "spin", "serve", "receive", "dispatch", "control_step", "step", "law", "send",
            "log_row")}
        return {"receive (select, recvmsg, parse, tlog)": c["receive"],
                "dispatch (on_message)": c["dispatch"],
                "serve: heartbeat, commands, timesync": c["serve"] - c["receive"] - c["dispatch"],
                "law (controller update)": c["law"],
                "reference, differentiator, setpoint": c["step"] - c["law"],
                "send (pack, sendto, tlog)": c["send"],
                "log row (DEBUG_FLOAT_ARRAY, history)": c["log_row"],
                "control step: phase, take, message": (c["control_step"] - c["step"]
                                                       - c["send"] - c["log_row"]),
                "loop: decide, check_link, status, flush": (c["spin"] - c["serve"]
                                                            - c["control_step"]),
                "spin iterations per step": self.calls.get("spin", 0) / n,
                "law's filter re-discretisations (dt changed)": self.calls.get("discretise", 0),
                "  their CPU, us per step": self.cpu.get("discretise", 0) / n / 1e3}


def install_parts(parts: Parts, controller_cls: Any) -> None:
    """The timers around the flight's parts (in this process only)."""
    from smc_offboard.control.filters import CommandFilter
    from smc_offboard.offboard.control_loop import ControlLoop
    from smc_offboard.offboard.flight import OffboardFlight
    from smc_offboard.offboard.flight_record import FlightRecord
    from smc_offboard.offboard.session import Session

    for owner, name, label in ((OffboardFlight, "_spin", "spin"), (Session, "serve", "serve"),
                               (link, "receive", "receive"), (Session, "on_message", "dispatch"),
                               (OffboardFlight, "_control_step", "control_step"),
                               (ControlLoop, "step", "step"), (controller_cls, "update", "law"),
                               (MavlinkPort, "send", "send"),
                               (FlightRecord, "log_internals", "log_row"),
                               (CommandFilter, "_discretise", "discretise")):
        parts.wrap(owner, name, label)


def _personality(a: argparse.Namespace, sink_port: int) -> list[str]:
    """The SITL's autopilot and vehicle: PX4 (its GCS link to ``sink_port``, the offboard on
    its API link) or ArduCopter (the offboard on an ``--out`` link, its TCP port free)."""
    if a.autopilot == "ardupilot":
        return ["--autopilot", "ardupilot", "--vehicle", "ardupilot-quad", "--tcp", "0"]
    vehicle = ["--vehicle", "px4-sihsim-quadx"] if a.px4_version != "1.13" else []
    return ["--px4-version", a.px4_version, *vehicle, "--gcs-port", "0", "--api-port", "0",
            "--gcs-remote", f"127.0.0.1:{sink_port}"]


def _scenario_file(tmp: Path, seconds: float) -> Path:
    d = yaml.safe_load(params.scenario_path("s1").read_text())
    d["duration_s"] = seconds
    path = tmp / "bench_s1.yaml"
    path.write_text(yaml.safe_dump(d))
    return path


def run(a: argparse.Namespace) -> dict[str, Any]:
    """One flight; the summary plus the whole process's CPU and the time after the flight."""
    profile = cProfile.Profile() if a.profile else None
    probe = Probe(profile)
    probe.drop = frozenset(a.drop)
    children: list[subprocess.Popen[bytes]] = []
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # the SITL's GCS link talks here
    sink.bind(("127.0.0.1", 0))
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        sc = _scenario_file(tmp, a.seconds)
        # PX4 1.14+'s estimator origin is not the ground: it is anchored by a take-off
        airborne = a.autopilot == "ardupilot" or a.px4_version == "1.13"
        sitl = [sys.executable, "-m", "smc_sitl.cli", "--realtime", "--quiet", "--spawn",
                "scenario" if airborne else "ground", "--scenario", str(sc),
                *_personality(a, sink.getsockname()[1])]
        if a.sitl_spin_us is not None:
            sitl += ["--spin-us", f"{a.sitl_spin_us:g}"]
        if a.sitl_rt:
            sitl += ["--rt-priority", str(a.sitl_rt)]
        install(probe, sitl, children)
        if a.breakdown:
            from smc_offboard.control.sosmc_hw import HardwareSOSMC

            probe.parts = Parts()
            install_parts(probe.parts, HardwareSOSMC)
        argv = ["--connect", "udpin:127.0.0.1:0", *(["--no-takeoff"] if airborne else []),
                "--no-land", "--quiet",
                "--rate", f"{a.rate:g}", "--output", a.output, "--scenario", str(sc),
                "--out", str(a.out or tmp / "out")]
        if a.autopilot == "ardupilot":
            argv += ["--vehicle", "ardupilot-quad", "--set-guid-options"]
        elif a.px4_version != "1.13":
            argv += ["--vehicle", "px4-sihsim-quadx"]
        if a.no_figures:
            argv.append("--no-figures")
        if a.sched_slice_us is not None:
            argv += ["--sched-slice-us", str(a.sched_slice_us)]
        if a.rt_priority is not None:
            argv += ["--rt-priority", str(a.rt_priority)]
        if a.nice:
            os.setpriority(os.PRIO_PROCESS, 0, a.nice)  # this process only (not the SITL's)
        cpu0, wall0 = time.process_time(), time.perf_counter()
        try:
            with contextlib.redirect_stdout(io.StringIO()):
                rc = offboard_cli.main(argv)
        finally:
            for child in children:
                child.terminate()
                child.wait(10)
            sink.close()
        cpu1, wall1 = time.process_time(), time.perf_counter()
    if rc != 0:
        raise SystemExit(f"smc-offboard exited {rc}")
    out = summarise(probe, a.rate)
    out.update({"process_cpu_s": cpu1 - cpu0, "process_wall_s": wall1 - wall0,
                "after_flight_s": wall1 - probe.marks_perf[1] / 1e9})
    if profile is not None:
        text = io.StringIO()
        pstats.Stats(profile, stream=text).sort_stats("tottime").print_stats(a.profile)
        out["profile"] = text.getvalue()
        text = io.StringIO()
        pstats.Stats(profile, stream=text).sort_stats("cumulative").print_stats(a.profile)
        out["profile_cumulative"] = text.getvalue()
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--result", type=Path, required=True, help="write the row's JSON here")
    p.add_argument("--seconds", type=float, default=20.0, help="scored phase length")
    p.add_argument("--rate", type=float, default=250.0)
    p.add_argument("--output", default="rates", choices=("rates", "attitude", "actuator"))
    p.add_argument("--autopilot", choices=("px4", "ardupilot"), default="px4",
                   help="the SITL's personality: PX4 (--px4-version) or ArduCopter (vehicle "
                        "ardupilot-quad, the rates output)")
    p.add_argument("--px4-version", default="1.13",
                   help="the SITL's PX4 (default: smc-sitl's, 1.13; 1.14+ takes no actuator "
                        "output, and its estimator origin is not the ground: 1.14+ flights "
                        "start on the ground and take off before the scored phase)")
    p.add_argument("--rt-priority", type=int, default=None, metavar="N",
                   help="smc-offboard's --rt-priority (default: its own, SCHED_FIFO 10 in real "
                        "time where permitted; 0: the normal scheduler)")
    p.add_argument("--drop", action="append", default=[], metavar="MSG",
                   help="discard this message type on arrival, as if it were not streamed")
    p.add_argument("--nice", type=int, default=0, help="setpriority of this process")
    p.add_argument("--sched-slice-us", type=int, default=None, metavar="US",
                   help="smc-offboard's --sched-slice-us (default: its own)")
    p.add_argument("--no-figures", action="store_true")
    p.add_argument("--profile", type=int, default=0, metavar="N",
                   help="cProfile the scored phase, keep the top N functions")
    p.add_argument("--out", type=Path, default=None,
                   help="keep the flight's outputs here (default: a temporary directory)")
    p.add_argument("--breakdown", action="store_true",
                   help="time the loop's parts (thread CPU; adds its own cost)")
    p.add_argument("--sitl-spin-us", type=float, default=None, help="smc-sitl --spin-us")
    p.add_argument("--sitl-rt", type=int, default=0, help="smc-sitl --rt-priority (0: none)")
    a = p.parse_args()
    out = run(a)
    ru = resource.getrusage(resource.RUSAGE_SELF)  # the whole process, imports included
    out["self_total_cpu_s"] = ru.ru_utime + ru.ru_stime
    a.result.write_text(json.dumps(out))


if __name__ == "__main__":
    main()
