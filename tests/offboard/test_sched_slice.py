"""``smc-offboard --sched-slice-us US``: on Linux 6.12+ a real-time flight on the normal
scheduler asks for a 0.4 ms EEVDF slice by default (the kernel's in lockstep, with 0, or on
SCHED_FIFO), reset in the
children it starts; a value outside 0 / 100..100000, or one beside --rt-priority: one line and
exit 2. Each case runs in a child process, so this one's scheduling is untouched."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from smc_offboard.cli.offboard import main as offboard_main
from smc_offboard.offboard import scheduling

#: the child: back to the kernel's slice on SCHED_OTHER first (it inherits this worker's
#: thread, which an in-process real-time flight before may have left with a 0.4 ms slice, and
#: Python's sched_setscheduler, as test_rt_priority's fixture uses, keeps a custom slice), then
#: parse the flags as smc-offboard does, apply the process options, report this thread's slice
#: and a forked child's, from /proc (not through the code under test)
_CHILD = """
import ctypes, json, os, platform, struct, subprocess, sys
from smc_offboard.cli.offboard import build_parser
from smc_offboard.cli.offboard_options import apply_process_options
from smc_offboard.offboard.scheduling import SYS_SCHED_SETATTR

if platform.machine() in SYS_SCHED_SETATTR:  # sched_attr VER1, runtime 0: the kernel's slice
    attr = struct.pack("IIQiIQQQII", 56, os.SCHED_OTHER, 0,
                       os.getpriority(os.PRIO_PROCESS, 0), 0, 0, 0, 0, 0, 0)
    ctypes.CDLL(None).syscall(SYS_SCHED_SETATTR[platform.machine()], 0,
                              ctypes.create_string_buffer(attr), 0)

def slice_ns(path):
    for line in open(path):
        if line.startswith("se.slice"):
            return int(line.split(":")[1])

before = slice_ns("/proc/thread-self/sched")
problem = apply_process_options(build_parser().parse_args(sys.argv[1:]))
child = subprocess.run(["grep", "se.slice", "/proc/self/sched"], capture_output=True,
                       text=True).stdout
print(json.dumps({"before": before, "after": slice_ns("/proc/thread-self/sched"),
                  "child": int(child.split(":")[1]) if child else None, "problem": problem}))
"""


def _kernel_takes_slices() -> bool:
    """Linux 6.12 or newer (sched_attr.sched_runtime sets SCHED_OTHER's slice there), on a
    machine whose sched_setattr number the module knows."""
    if sys.platform != "linux" or os.uname().machine not in scheduling.SYS_SCHED_SETATTR:
        return False
    major, minor = (int(x) for x in os.uname().release.split(".")[:2])
    return (major, minor) >= (6, 12)


def _applied(*flags: str) -> dict[str, object]:
    done = subprocess.run([sys.executable, "-c", _CHILD, *flags], capture_output=True,
                          text=True, check=True)
    out: dict[str, object] = json.loads(done.stdout)
    return out


REALTIME = ("--connect", "udpin:127.0.0.1:0")


def test_a_realtime_flight_asks_for_a_short_slice_and_its_children_do_not_inherit_it() -> None:
    """On the normal scheduler (``--rt-priority 0``; by default the flight takes SCHED_FIFO
    where permitted, and asks for the slice where not: test_rt_priority)."""
    r = _applied(*REALTIME, "--rt-priority", "0")
    assert r["problem"] is None
    assert r["before"] is not None, "this kernel reports no EEVDF slice"
    if _kernel_takes_slices():
        assert r["after"] == 400_000, r
    else:
        assert r["after"] == r["before"], r
    assert r["child"] == r["before"], r


def test_an_asked_slice_is_taken_in_microseconds() -> None:
    r = _applied(*REALTIME, "--sched-slice-us", "750")
    assert r["problem"] is None
    assert r["after"] == (750_000 if _kernel_takes_slices() else r["before"]), r


@pytest.mark.parametrize("flags", [("--sitl",), ("--sitl", "--lockstep"),
                                   (*REALTIME, "--sched-slice-us", "0")])
def test_lockstep_or_zero_leaves_the_kernel_s_slice(flags: tuple[str, ...]) -> None:
    r = _applied(*flags)
    assert r["problem"] is None
    assert r["after"] == r["before"], r


@pytest.mark.parametrize("value", ["99", "100001", "-5"])
def test_a_slice_outside_the_kernel_s_range_is_refused(
        value: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = offboard_main([*REALTIME, "--sched-slice-us", value, "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and f"--sched-slice-us {value}" in err[0] and "100..100000" in err[0]


def test_a_slice_beside_rt_priority_is_refused(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    rc = offboard_main([*REALTIME, "--rt-priority", "5", "--sched-slice-us", "400", "--out",
                        str(tmp_path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and "--sched-slice-us" in err[0] and "--rt-priority" in err[0], err


def test_a_thread_on_another_policy_is_left_as_it_is(monkeypatch: pytest.MonkeyPatch) -> None:
    """GIVEN this thread on SCHED_FIFO (as under ``chrt -f``) THEN no sched_setattr is made
    (it would put the thread back on SCHED_OTHER) and the reason names the scheduler."""
    monkeypatch.setattr(os, "sched_getscheduler", lambda _pid: os.SCHED_FIFO)

    def no_call(*_: object) -> object:
        raise AssertionError("sched_setattr called on a SCHED_FIFO thread")

    monkeypatch.setattr(scheduling.ctypes, "CDLL", no_call)
    why = scheduling.request_slice(400, 0)
    assert why is not None and "normal scheduler" in why
