"""``smc-offboard --rt-priority N``: SCHED_FIFO at priority N with reset-on-fork (a child it
starts, a SITL, runs on the normal scheduler); outside 1..99, or where SCHED_FIFO is not
permitted, one line naming the flag and exit 2."""

from __future__ import annotations

import errno
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from smc_offboard.cli.offboard import main as offboard_main

FIFO_ON_FORK_RESET = os.SCHED_FIFO | os.SCHED_RESET_ON_FORK
_PROBE = ("import os; os.sched_setscheduler(0, os.SCHED_FIFO | os.SCHED_RESET_ON_FORK, "
          "os.sched_param(1))")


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
    """GIVEN ``--rt-priority 7`` and a vehicle file that is not there (so nothing flies: the
    options apply before the files are read) THEN where SCHED_FIFO is permitted this process
    runs at SCHED_FIFO 7 with reset-on-fork and a child it starts on SCHED_OTHER; where it is
    not, one line naming the flag and "not permitted", exit 2, the scheduler unchanged."""
    permitted = _fifo_permitted()
    rc = offboard_main(["--sitl", "--lockstep", "--rt-priority", "7", "--vehicle",
                        str(tmp_path / "missing.yaml"), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    if permitted:
        assert "--rt-priority" not in err[0] and "missing.yaml" in err[0], err
        assert os.sched_getscheduler(0) == FIFO_ON_FORK_RESET
        assert os.sched_getparam(0).sched_priority == 7
        child = subprocess.run([sys.executable, "-c",
                                "import os; print(os.sched_getscheduler(0))"],
                               capture_output=True, text=True, check=True)
        assert int(child.stdout) == os.SCHED_OTHER
    else:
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
