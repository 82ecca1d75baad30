"""``smc-offboard``'s safety options (``--check``, ``--signing-key``, ``--shadow``, the flight
envelope and its overrides), its process options (``--rt-priority``, ``--sched-slice-us``) and
the check of a ``--connect`` string."""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import sys
from pathlib import Path
from typing import Any

from smc_offboard.core import params
from smc_offboard.core.params_check import Where, check_overrides
from smc_offboard.offboard import scheduling

#: pymavlink connection strings that carry HOST:PORT.
NETWORK = re.compile(r"^(udpin|udpout|udp|udpbcast|tcp|tcpin):(?P<host>[^:]*):(?P<port>[^:]+)$")

#: The envelope's flags: (flag, key of params/envelope.yaml).
ENVELOPE_FLAGS = (("max-tilt", "max_tilt_deg"), ("max-body-rate", "max_body_rate_deg_s"),
                  ("min-altitude", "min_altitude_m"), ("max-altitude", "max_altitude_m"),
                  ("max-tracking-error", "max_tracking_error_m"),
                  ("tracking-hold", "tracking_hold_s"), ("saturation-hold", "saturation_hold_s"))
FENCE = re.compile(r"^(cylinder:(?P<r>[^,]+)|box:(?P<x>[^,]+),(?P<y>[^,]+))$")


def add_safety_options(p: argparse.ArgumentParser) -> None:
    """--check, --signing-key, --shadow, the envelope."""
    p.add_argument("--check", action="store_true",
                   help="run the pre-flight checks only (telemetry rates, TIMESYNC round trip, "
                        "what the autopilot does if this process dies, the vehicle file "
                        "against the autopilot), arm nothing, exit 0 when all pass, 1 when one "
                        "refused; the log goes to --out/check.tlog")
    p.add_argument("--signing-key", metavar="PASSPHRASE",
                   help="MAVLink 2 signing: key = SHA-256 of the passphrase (as MAVProxy and "
                        "smc-sitl --signing-key); everything sent is signed, only messages "
                        "signed with the same key are taken; with --sitl the SITL gets it too")
    p.add_argument("--shadow", action="store_true",
                   help="the autopilot's own controller flies the reference (position "
                        "setpoints); --controller runs beside it on the same telemetry and its "
                        "would-be setpoints go into history.npz beside the autopilot's "
                        "ATTITUDE_TARGET; metrics.json \"shadow\" and smc-log report give GO / "
                        "NO-GO")
    e = p.add_argument_group("flight envelope (a breach hands the vehicle to the autopilot's "
                             "position hold, PX4 AUTO.LOITER / ArduCopter BRAKE, exit 1)")
    e.add_argument("--envelope", type=Path, metavar="FILE",
                   help="the limits (default: the parameter directory's envelope.yaml)")
    e.add_argument("--no-envelope", action="store_true", help="check no limit")
    units = {"max-tilt": "DEG", "max-body-rate": "DEG_S", "tracking-hold": "S",
             "saturation-hold": "S"}
    for flag, key in ENVELOPE_FLAGS:
        e.add_argument(f"--{flag}", type=float, metavar=units.get(flag, "M"),
                       help=f"override {key}")
    e.add_argument("--fence", metavar="cylinder:R|box:X,Y",
                   help="the geofence about the take-off point: a cylinder of radius R m, or a "
                        "box of |east| <= X and |north| <= Y m")


def _fence(text: str) -> dict[str, Any]:
    """--fence as envelope keys (raw strings checked by the loader), or ValueError."""
    m = FENCE.match(text)
    if m is None:
        raise ValueError("expected cylinder:R or box:X,Y")
    if m.group("r") is not None:
        return {"fence": "cylinder", "fence_radius_m": float(m.group("r"))}
    return {"fence": "box", "fence_half_x_m": float(m.group("x")),
            "fence_half_y_m": float(m.group("y"))}


#: The EEVDF slice a real-time flight asks for by default, us (:mod:`..offboard.scheduling`):
#: a little longer than a 250 Hz step's CPU on this project's 2-core machine.
DEFAULT_SLICE_US = 400
#: The SCHED_FIFO priority a real-time flight asks for by default. PX4 on Linux starts its own
#: tasks at SCHED_FIFO and falls back to the normal scheduler where that is refused
#: (``px4_task_spawn_cmd``); so does the offboard. 10 is below the kernel's interrupt threads
#: (50) and the priority the budget bench's SITL stands for an autopilot at.
DEFAULT_RT_PRIORITY = 10

#: The policy and priority this process had before it took SCHED_FIFO, for
#: :func:`restore_scheduler`; None when it took none.
_before_fifo: tuple[int, int] | None = None


def add_process_options(p: argparse.ArgumentParser) -> None:
    """--rt-priority, --sched-slice-us."""
    p.add_argument("--rt-priority", type=int, default=None, metavar="N",
                   help="run the flight at SCHED_FIFO priority N (1-99; needs CAP_SYS_NICE or "
                        "root; exit 2 where refused); 0: the normal scheduler; a SITL child it "
                        "starts is not given it (smc-sitl has its own --rt-priority) (default: "
                        f"in real time SCHED_FIFO {DEFAULT_RT_PRIORITY} where permitted, as PX4 "
                        "runs its own tasks on Linux, else the normal scheduler with "
                        "--sched-slice-us; in lockstep the normal scheduler)")
    p.add_argument("--sched-slice-us", type=int, default=None, metavar="US",
                   help="on the normal scheduler, ask Linux 6.12+ for an EEVDF slice of US "
                        f"microseconds ({scheduling.SLICE_MIN_US}-{scheduling.SLICE_MAX_US}; "
                        "no privilege needed), so that a telemetry datagram wakes the offboard "
                        "at once beside a busy process; about 1.5x a control step's CPU; 0: "
                        "the kernel's slice; given, the flight stays on the normal scheduler "
                        f"(default: {DEFAULT_SLICE_US} in real time without SCHED_FIFO, the "
                        "kernel's in lockstep)")


def apply_process_options(args: argparse.Namespace) -> str | None:
    """Set what :func:`add_process_options` asked for; why not (one line), or None. A slice
    asked for that the kernel does not take (before Linux 6.12) is said on stderr and flown
    without; the default SCHED_FIFO, where refused, silently falls back to the slice.
    :func:`restore_scheduler` undoes SCHED_FIFO after the flight."""
    if args.sched_slice_us is not None and args.sched_slice_us != 0 and not (
            scheduling.SLICE_MIN_US <= args.sched_slice_us <= scheduling.SLICE_MAX_US):
        return (f"--sched-slice-us {args.sched_slice_us}: must be 0 or within "
                f"{scheduling.SLICE_MIN_US}..{scheduling.SLICE_MAX_US}")
    if args.rt_priority is None:  # the default: SCHED_FIFO in real time where permitted
        if (is_lockstep(args) or args.sched_slice_us is not None or not _on_normal_scheduler()
                or _take_fifo(DEFAULT_RT_PRIORITY) is not None):
            _apply_slice(args)
        return None
    if not args.rt_priority:
        _apply_slice(args)
        return None
    if args.sched_slice_us:
        return "--sched-slice-us is the normal scheduler's: not with --rt-priority"
    if not 1 <= args.rt_priority <= 99:
        return f"--rt-priority {args.rt_priority}: must be within 1..99"
    why = _take_fifo(args.rt_priority)
    if why is not None:
        return (f"--rt-priority {args.rt_priority}: SCHED_FIFO not permitted ({why}; "
                f"needs CAP_SYS_NICE or root)")
    return None


def restore_scheduler() -> None:
    """The scheduler this process had before :func:`apply_process_options` took SCHED_FIFO
    (after the flight: figures and files are no real-time work, and an in-process caller, a
    test, goes on as it was); nothing when it took none."""
    global _before_fifo
    if _before_fifo is None:
        return
    policy, priority = _before_fifo
    _before_fifo = None
    with contextlib.suppress(OSError):  # lowering a policy is always permitted
        os.sched_setscheduler(0, policy, os.sched_param(priority))


def _on_normal_scheduler() -> bool:
    """This thread is on SCHED_OTHER (not, say, under ``chrt``: then it is left as it is)."""
    try:
        return (os.sched_getscheduler(0) & ~os.SCHED_RESET_ON_FORK) == os.SCHED_OTHER
    except (AttributeError, OSError):
        return False


def _take_fifo(priority: int) -> str | None:
    """SCHED_FIFO at ``priority``, reset on fork (children, a SITL, get the normal scheduler);
    None when taken, else why not."""
    global _before_fifo
    try:
        before = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
        os.sched_setscheduler(0, os.SCHED_FIFO | os.SCHED_RESET_ON_FORK,
                              os.sched_param(priority))
    except (AttributeError, OSError) as exc:
        return exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
    if _before_fifo is None:
        _before_fifo = before
    return None


def is_lockstep(args: argparse.Namespace) -> bool:
    """The autopilot is a lockstep simulator: ``--lockstep``, or ``--sitl`` without
    ``--realtime``."""
    return bool(args.lockstep or (args.sitl and not args.realtime))


def _apply_slice(args: argparse.Namespace) -> None:
    """The slice asked for, or by default in real time (a lockstep flight waits for its
    simulator, not for the CPU)."""
    slice_us = args.sched_slice_us
    if slice_us is None:
        slice_us = 0 if is_lockstep(args) else DEFAULT_SLICE_US
    if not slice_us:
        return
    why = scheduling.request_slice(slice_us, os.getpriority(os.PRIO_PROCESS, 0))
    if why is not None and args.sched_slice_us is not None:
        print(f"smc-offboard: --sched-slice-us {slice_us}: {why}; flying without",
              file=sys.stderr)


def safety_problem(args: argparse.Namespace) -> str | None:
    """What is wrong with --shadow and the envelope flags (one line), or None."""
    if args.shadow:
        if args.controller == "px4_cascade":
            return "--shadow runs a law beside the autopilot's cascade: not px4_cascade"
        if args.output is not None:
            return ("--shadow flies the autopilot's own controller on position setpoints; the "
                    f"law's would-be setpoints are rates: no --output {args.output}")
    if args.fence is not None:
        try:
            _fence(args.fence)
        except ValueError as exc:
            return f"--fence {args.fence}: {exc}"
    return None


def envelope_of(args: argparse.Namespace) -> params.EnvelopeParams | None:
    """The envelope flown: --envelope FILE, else envelope.yaml of --params (the shipped one
    when that directory has none), with the flags applied; None with --no-envelope. Raises
    ParamError naming the file and key, or the flag."""
    if args.no_envelope:
        return None
    path = args.envelope
    if path is None:
        path = args.params / "envelope.yaml"
        if not path.is_file():
            path = params.PARAMS_DIR / "envelope.yaml"
    env = params.load_envelope(path)
    changes: dict[str, Any] = {}
    for flag, key in ENVELOPE_FLAGS:
        value = getattr(args, flag.replace("-", "_"))
        if value is not None:
            changes.update(check_overrides(params.EnvelopeParams, {key: value},
                                           Where(f"--{flag}")))
    if args.fence is not None:
        changes.update(check_overrides(params.EnvelopeParams, _fence(args.fence),
                                       Where(f"--fence {args.fence}")))
    env = params.replace_checked(env, changes, "flags")
    if not env.min_altitude_m < env.max_altitude_m:
        raise params.ParamError(f"--min-altitude / --max-altitude: {env.min_altitude_m:g} m "
                                f"must be below {env.max_altitude_m:g} m")
    return env


def url_problem(url: str) -> str | None:
    """A --connect string pymavlink would misread (one line), or None."""
    m = NETWORK.match(url)
    if m is not None:
        if not m.group("port").isdigit() or not 0 <= int(m.group("port")) <= 65535:
            return f"--connect {url}: the port must be a number within 0..65535"
        return None
    scheme = url.split(":", 1)[0]
    drive = len(scheme) == 1 and url[1:3] in (":\\", ":/")  # a Windows path, C:\...
    if ":" in url and scheme != "mcast" and not drive:
        return (f"--connect {url}: not a connection string (udpin:HOST:PORT, "
                f"udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT or a serial device "
                f"such as /dev/ttyACM0,921600)")
    return None


__all__ = ["ENVELOPE_FLAGS", "NETWORK", "add_safety_options", "envelope_of", "safety_problem",
           "url_problem"]
