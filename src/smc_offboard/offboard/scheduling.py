"""The offboard's request to Linux's scheduler: a short EEVDF slice on the normal policy.

Linux 6.6+ schedules SCHED_OTHER tasks by EEVDF; since 6.12 a task may ask for its own slice
(``sched_attr.sched_runtime`` of ``sched_setattr``, no privilege needed; the kernel clamps it to
0.1-100 ms). A woken task whose slice is shorter than the running one's preempts it at once
(the kernel's PREEMPT_SHORT); with the default slice (0.7 ms x (1 + log2 CPUs), 1.4 ms on two)
it waits until the running task's slice ends, noticed at the next tick. The offboard wakes for
each telemetry datagram and computes for a few hundred microseconds, so a slice a little
longer than that burst lets it preempt a busy process beside it without being preempted
itself mid-step. Measured (``bench/companion_budget.py --load 2``, 250 Hz, about 230 us of CPU
per step): p99 from arrival to setpoint 1.10-1.17 ms with the kernel's slice, 0.30-0.32 ms
with 0.4 ms, 0.40 ms with 0.25 ms, 1.10-1.16 ms with 0.6-1 ms; 0.1 ms (shorter than a
step) raised the step's own p99 to 0.8-1.7 ms.
"""

from __future__ import annotations

import ctypes
import os
import platform
import struct

#: sched_setattr's system call number per machine (the C library has no wrapper).
SYS_SCHED_SETATTR = {"x86_64": 314, "aarch64": 274, "armv7l": 380, "armv6l": 380}
#: struct sched_attr (size, policy, flags, nice, priority, runtime, deadline, period,
#: util_min, util_max): SCHED_ATTR_SIZE_VER1
_SCHED_ATTR = struct.Struct("IIQiIQQQII")
SCHED_FLAG_RESET_ON_FORK = 0x01
#: the range the kernel clamps a requested slice to, us
SLICE_MIN_US, SLICE_MAX_US = 100, 100_000


def slice_ns() -> int | None:
    """This thread's EEVDF slice, ns (``se.slice`` of /proc/thread-self/sched); None where the
    kernel does not report one (before 6.6, or not Linux)."""
    try:
        with open("/proc/thread-self/sched") as f:
            for line in f:
                if line.startswith("se.slice"):
                    return int(line.split(":")[1])
    except (OSError, ValueError, IndexError):
        return None
    return None


def request_slice(slice_us: int, nice: int) -> str | None:
    """Ask for a slice of ``slice_us`` for this thread on SCHED_OTHER at ``nice``, reset in
    children it forks (a SITL it starts gets the kernel's defaults); None when the kernel
    reports the slice asked for, else why not: a thread on another policy (SCHED_FIFO: left
    as it is), before Linux 6.12, another OS or machine, or the call refused."""
    try:
        policy = os.sched_getscheduler(0) & ~os.SCHED_RESET_ON_FORK
    except (AttributeError, OSError):
        return "no Linux scheduler here"
    if policy != os.SCHED_OTHER:
        return "this process is not on the normal scheduler"
    number = SYS_SCHED_SETATTR.get(platform.machine())
    if number is None:
        return f"sched_setattr's number on {platform.machine()} is not known"
    attr = _SCHED_ATTR.pack(_SCHED_ATTR.size, os.SCHED_OTHER, SCHED_FLAG_RESET_ON_FORK, nice, 0,
                            slice_us * 1000, 0, 0, 0, 0)
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        done = libc.syscall(number, 0, ctypes.create_string_buffer(attr), 0)
    except (OSError, AttributeError):
        return "no sched_setattr"
    if done != 0:
        return f"sched_setattr refused it ({os.strerror(ctypes.get_errno())})"
    if slice_ns() != slice_us * 1000:
        return "the kernel keeps its own slice (needs Linux 6.12+)"
    return None


__all__ = ["SLICE_MAX_US", "SLICE_MIN_US", "request_slice", "slice_ns"]
