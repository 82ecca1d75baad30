"""Clock pacing (fake time), the stream schedule, and the CLI."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest
from smc_sitl import cli
from smc_sitl.clock import Pacer, SimClock
from smc_sitl.streams import StreamSchedule as _Streams


class FakeTime:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        self.t += 1e-6  # every reading costs a microsecond
        return self.t


def test_pacer_uses_absolute_deadlines():
    now = FakeTime()
    p = Pacer(0.001, now=now)
    served = []

    def io(timeout: float) -> None:
        served.append(timeout)
        now.t += timeout

    p.start()
    t0 = now.t
    for _ in range(1000):
        p.wait(io)
        now.t += 0.0004  # the step's own work
    # 1000 periods later we are at t0 + 1 s (+ the last step), not drifting by per-step errors
    assert now.t - t0 == pytest.approx(1.0 + 0.0004, abs=2e-5)
    assert max(p.errors_s) < 1e-5 and served


def test_pacer_spinning_a_whole_period_never_sleeps_but_polls_io():
    now = FakeTime()
    p = Pacer(0.001, now=now, spin_s=0.001)
    timeouts = []
    p.start()
    for _ in range(10):
        p.wait(timeouts.append)
    assert timeouts and all(t == 0.0 for t in timeouts)  # polled, never slept
    assert max(p.errors_s) < 5e-6


def test_pacer_reanchors_after_a_stall():
    now = FakeTime()
    p = Pacer(0.001, now=now, max_lag_s=0.05)
    p.start()
    now.t += 1.0  # the process was stopped for a second
    p.wait(lambda dt: None)
    assert p.reanchors == 1
    p.wait(lambda dt: setattr(now, "t", now.t + dt))
    assert p.errors_s[-1] < 1e-4  # on time again, no burst of catch-up steps


def test_sim_clock_integer_microseconds():
    c = SimClock(1000)
    for _ in range(10_000):
        c.advance()
    assert c.t_us == 10_000_000 and c.t_s == 10.0 and c.steps == 10_000


def test_stream_schedule():
    s = _Streams({30: 10_000, 31: 0})  # 100 Hz, off
    due = [t for t in range(0, 1_000_001, 1000) if 30 in s.due(t)]
    assert len(due) == 101 and due[1] - due[0] == 10_000
    s.set(31, 250_000, 1_000_000)
    assert 31 in s.due(1_000_000) and 31 not in s.due(1_100_000) and 31 in s.due(1_250_000)
    s.set(30, 0, 1_250_000)
    assert all(30 not in s.due(t) for t in range(1_250_000, 1_400_000, 1000))


def test_streams_of_one_rate_leave_together_whenever_each_was_asked_for():
    """GIVEN two 250 Hz streams asked for 1.3 ms apart (the offboard's requests wait for each
    other's ACK) WHEN the simulator ticks every 0.5 ms THEN both are due on the same ticks, 4 ms
    apart, as ATTITUDE and LOCAL_POSITION_NED leave the real PX4 and ArduPilot together."""
    s = _Streams({})
    s.set(30, 4_000, 10_200)
    s.set(32, 4_000, 11_500)
    ticks = {30: [], 32: []}
    for t in range(10_000, 50_001, 500):
        for mid in s.due(t):
            ticks[mid].append(t)
    assert ticks[30] == ticks[32] == list(range(12_000, 50_001, 4_000))


@pytest.mark.parametrize("argv", [["--speed", "0"], ["--out", "tcp:1.2.3.4:5"],
                                  ["--gcs-remote", "nohost"], ["--lockstep", "--realtime"]])
def test_cli_rejects_bad_flags(argv):
    with pytest.raises(SystemExit) as e:
        cli.main(argv)
    assert e.value.code == 2


def test_cli_parameter_errors_exit_2(tmp_path, capsys):
    assert cli.main(["--spawn", "scenario"]) == 2
    assert "needs --scenario" in capsys.readouterr().err
    assert cli.main(["--params", str(tmp_path)]) == 2
    assert "sitl.yaml" in capsys.readouterr().err
    assert cli.main(["--lockstep-steps", "0"]) == 2


def test_cli_parser_defaults():
    a = cli.build_parser().parse_args([])
    assert (a.spawn, a.bind, a.lockstep, a.speed, a.out) == ("ground", "127.0.0.1", False, 1.0, [])


@pytest.mark.loopback
def test_cli_runs_for_a_duration_in_process(capsys):
    assert cli.main(["--gcs-port", "0", "--api-port", "0", "--duration", "0.2", "--speed", "4",
                     "--gcs-remote", "127.0.0.1:9", "--api-remote", "127.0.0.1:9"]) == 0
    assert "real time x4" in capsys.readouterr().err


@pytest.mark.loopback
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signals_stop_cleanly(sig):
    p = subprocess.Popen([sys.executable, "-m", "smc_sitl.cli", "--gcs-port", "0", "--api-port",
                          "0", "--gcs-remote", "127.0.0.1:9", "--api-remote", "127.0.0.1:9"],
                         stderr=subprocess.PIPE, text=True)
    assert "smc-sitl:" in p.stderr.readline()  # started
    time.sleep(0.2)
    p.send_signal(sig)
    assert p.wait(5) == 0
    assert "Traceback" not in p.stderr.read()
    p.stderr.close()
