"""``smc-offboard --rt-priority N``: SCHED_FIFO at priority N with reset-on-fork (a child it
starts, a SITL, runs on the normal scheduler); outside 1..99, or where SCHED_FIFO is not
permitted, one line naming the flag and exit 2. By default a real-time flight takes SCHED_FIFO
10 where permitted (as PX4 runs its own tasks on Linux) and silently keeps the normal scheduler
where not; lockstep, ``--rt-priority 0`` or ``--sched-slice-us`` keep the normal scheduler; the
flight gives SCHED_FIFO back when it ends."""

from __future__ import annotations

import errno
import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from smc_offboard.cli.offboard import build_parser
from smc_offboard.cli.offboard import main as offboard_main
from smc_offboard.cli.offboard_options import apply_process_options, restore_scheduler
from smc_offboard.offboard import scheduling

_PROBE = ("import os; os.sched_setscheduler(0, os.SCHED_FIFO | os.SCHED_RESET_ON_FORK, "
          "os.sched_param(1))")


#: a real-time flight's connection (nothing is opened: the tests stop before the link)
REALTIME = ("--connect", "udpin:127.0.0.1:0")
#: the child: optionally ``chrt -f 3`` first, then parse the flags as smc-offboard does, apply
#: the process options, report this thread's policy (without the reset-on-fork flag), whether
#: that flag is set, and the policy of a child it starts then, give SCHED_FIFO back
#: (restore_scheduler) and report them again: read from the OS, not from the code under test
_CHILD = """
import json, os, subprocess, sys
from smc_offboard.cli.offboard import build_parser
from smc_offboard.cli.offboard_options import apply_process_options, restore_scheduler

if sys.argv[1] == "chrt":
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(3))
problem = apply_process_options(build_parser().parse_args(sys.argv[2:]))
during = [os.sched_getscheduler(0) & ~os.SCHED_RESET_ON_FORK,
          os.sched_getparam(0).sched_priority]
reset = bool(os.sched_getscheduler(0) & os.SCHED_RESET_ON_FORK)
child = int(subprocess.run([sys.executable, "-c", "import os; print(os.sched_getscheduler(0))"],
                           capture_output=True, text=True, check=True).stdout)
restore_scheduler()
after = [os.sched_getscheduler(0) & ~os.SCHED_RESET_ON_FORK,
         os.sched_getparam(0).sched_priority]
print(json.dumps({"problem": problem, "during": during, "reset_on_fork": reset,
                  "child": child, "after": after}))
"""


def _applied(*flags: str, chrt: bool = False) -> dict[str, object]:
    done = subprocess.run([sys.executable, "-c", _CHILD, "chrt" if chrt else "-", *flags],
                          capture_output=True, text=True, check=True)
    out: dict[str, object] = json.loads(done.stdout)
    return out


def _policy() -> int:
    """This thread's policy without the reset-on-fork flag (an in-process real-time flight
    before, in this worker, asked for its EEVDF slice with it: test_sched_slice)."""
    return os.sched_getscheduler(0) & ~os.SCHED_RESET_ON_FORK


def _fifo_permitted() -> bool:
    """Whether this machine lets a process take SCHED_FIFO (root or CAP_SYS_NICE, and no
    container policy against it): tried in a child, so this process is untouched."""
    return subprocess.run([sys.executable, "-c", _PROBE], capture_output=True).returncode == 0


@pytest.fixture
def normal_scheduler() -> Iterator[None]:
    """This thread back on SCHED_OTHER after the test, whatever it set."""
    try:
        yield
    finally:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


@pytest.mark.parametrize("value", ["100", "-1", "1000"])
def test_a_priority_outside_1_to_99_is_refused(value: str, tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    rc = offboard_main(["--sitl", "--lockstep", "--rt-priority", value, "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and "--rt-priority" in err[0] and "1..99" in err[0], err
    assert _policy() == os.SCHED_OTHER


def test_a_priority_that_is_not_a_number_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        offboard_main(["--sitl", "--rt-priority", "high"])
    assert exc.value.code == 2
    assert "--rt-priority" in capsys.readouterr().err


def test_the_priority_is_taken_with_reset_on_fork_or_refused_where_not_permitted(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], normal_scheduler: None) -> None:
    """GIVEN ``--rt-priority 7`` THEN where SCHED_FIFO is permitted the process runs at
    SCHED_FIFO 7 with reset-on-fork, a child it starts on SCHED_OTHER, and the normal
    scheduler is back after the flight; where it is not (a vehicle file that is not there, so
    nothing flies: the options apply before the files are read), one line naming the flag and
    "not permitted", exit 2, the scheduler unchanged."""
    if _fifo_permitted():
        r = _applied("--sitl", "--lockstep", "--rt-priority", "7")
        assert r["problem"] is None
        assert r["during"] == [os.SCHED_FIFO, 7] and r["reset_on_fork"], r
        assert r["child"] == os.SCHED_OTHER and r["after"] == [os.SCHED_OTHER, 0], r
        return
    rc = offboard_main(["--sitl", "--lockstep", "--rt-priority", "7", "--vehicle",
                        str(tmp_path / "missing.yaml"), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    assert "--rt-priority 7" in err[0] and "not permitted" in err[0], err
    assert _policy() == os.SCHED_OTHER


def test_a_refused_scheduler_change_is_one_line_and_exit_2(
        tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    """GIVEN a kernel that refuses SCHED_FIFO (EPERM, as without CAP_SYS_NICE) THEN one line
    naming the flag, why, and what it needs; exit 2 before anything is read or flown."""
    def refuse(*_: object) -> None:
        raise PermissionError(errno.EPERM, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    rc = offboard_main(["--sitl", "--lockstep", "--rt-priority", "50", "--vehicle",
                        str(tmp_path / "missing.yaml"), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    assert "--rt-priority 50" in err[0] and "not permitted" in err[0], err
    assert "CAP_SYS_NICE" in err[0] and "missing.yaml" not in err[0], err


def test_a_realtime_flight_takes_fifo_10_by_default_and_gives_it_back() -> None:
    r = _applied(*REALTIME)
    assert r["problem"] is None
    if _fifo_permitted():
        assert r["during"] == [os.SCHED_FIFO, 10] and r["reset_on_fork"], r
        assert r["child"] == os.SCHED_OTHER, r
    else:
        assert r["during"] == [os.SCHED_OTHER, 0], r
    assert r["after"] == [os.SCHED_OTHER, 0], r


@pytest.mark.parametrize("flags", [("--sitl",), ("--sitl", "--lockstep"),
                                   (*REALTIME, "--rt-priority", "0"),
                                   (*REALTIME, "--sched-slice-us", "400"),
                                   (*REALTIME, "--sched-slice-us", "0")])
def test_lockstep_rt_priority_0_or_a_slice_keep_the_normal_scheduler(
        flags: tuple[str, ...]) -> None:
    r = _applied(*flags)
    assert r["problem"] is None
    assert r["during"] == [os.SCHED_OTHER, 0] == r["after"], r


def test_a_process_already_on_fifo_is_left_at_its_priority() -> None:
    """GIVEN ``chrt -f 3 smc-offboard ...`` (real time, no flag) THEN it stays at FIFO 3, also
    after the flight (the offboard gives back only what it took). Where SCHED_FIFO is not
    permitted the same is checked on a scheduler that reports FIFO and refuses every change."""
    if _fifo_permitted():
        r = _applied(*REALTIME, chrt=True)
        assert r["problem"] is None
        assert r["during"] == [os.SCHED_FIFO, 3] == r["after"], r
        return
    with pytest.MonkeyPatch.context() as m:
        def no_change(*_: object) -> None:
            raise AssertionError("the scheduler was changed")

        m.setattr(os, "sched_getscheduler", lambda _pid: os.SCHED_FIFO)
        m.setattr(os, "sched_setscheduler", no_change)
        m.setattr(scheduling, "request_slice", lambda _us, _nice: "not on the normal scheduler")
        args = build_parser().parse_args(list(REALTIME))
        assert apply_process_options(args) is None
        restore_scheduler()


def test_the_default_falls_back_to_the_slice_silently_where_fifo_is_refused(
        tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    """GIVEN a kernel that refuses SCHED_FIFO (EPERM) and a real-time flight with no flag THEN
    no line about it: the 0.4 ms slice is asked for on the normal scheduler instead, and the
    flight goes on (here to the missing vehicle file, its one line)."""
    def refuse(*_: object) -> None:
        raise PermissionError(errno.EPERM, "Operation not permitted")

    asked: list[int] = []
    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    monkeypatch.setattr(scheduling, "request_slice",
                        lambda us, _nice: asked.append(us))  # type: ignore[func-returns-value]
    rc = offboard_main([*REALTIME, "--vehicle", str(tmp_path / "missing.yaml"), "--out",
                        str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "missing.yaml" in err[0], err
    assert asked == [400]


def test_an_in_process_flight_gives_fifo_back_when_it_ends(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], normal_scheduler: None) -> None:
    """GIVEN a real-time flight in this process that ends early (a missing vehicle file) THEN
    this process is back on the normal scheduler when ``main`` returns."""
    rc = offboard_main([*REALTIME, "--vehicle", str(tmp_path / "missing.yaml"), "--out",
                        str(tmp_path / "out")])
    assert rc == 2 and "missing.yaml" in capsys.readouterr().err
    assert _policy() == os.SCHED_OTHER
    assert os.sched_getparam(0).sched_priority == 0
