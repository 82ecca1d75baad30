"""Ctrl-C (SIGINT) during an smc-offboard --sitl flight (marker ``loopback``): a finished
scored phase is written (metrics.json, figures, scenario_completed true) when the interruption
comes during the landing; a scored phase cut short gets scenario_completed false in
metrics.json and no "SMC end" in the tlog. The status lines (stderr is not a terminal here:
one line per phase change) tell the test when to interrupt."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from smc_offboard.core import params  # noqa: E402
from smc_offboard.wire import link  # noqa: E402
from smc_offboard.wire.log_schema import END_TEXT, PHASES, START_PREFIX  # noqa: E402

# alone: a real-time flight's pre-flight round trip (p99 <= 15 ms for PX4 1.13's actuator output)
# failed with the other xdist worker's lockstep flights beside it (p99 17-105 ms)
pytestmark = [pytest.mark.loopback, pytest.mark.alone]

_STATUS = re.compile(r"t_flight=\s*([\d.]+) s\s+t_scenario=\s*(\S+)/([\d.]+) s\s+\S+\s+"
                     r"\S+\s+(\w+)")


def _scenario(tmp_path: Path, duration_s: float) -> Path:
    d = yaml.safe_load((params.PARAMS_DIR / "scenarios" / "s1.yaml").read_text())
    d["duration_s"] = duration_s
    p = tmp_path / f"s1_{duration_s:g}s.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


def _sigint_default() -> None:
    """In the child: SIGINT as a terminal delivers it. A suite started in the background
    (``cmd &``) inherits SIGINT ignored, and Python then installs no KeyboardInterrupt handler:
    the child would not see the Ctrl-C this test sends."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _interrupt_in(tmp_path: Path, duration_s: float, phase: str, after_s: float,
                  *args: str) -> tuple[int, list[str], Path]:
    """Fly s1 cut to ``duration_s`` in real time; SIGINT ``after_s`` after the status line of
    ``phase``. Returns the exit code, the stderr lines and the output directory."""
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "smc_offboard.cli.offboard", "--sitl",
                             "--realtime", "--spawn", "scenario", "--rate", "100",
                             "--scenario", str(_scenario(tmp_path, duration_s)),
                             "--out", str(out), *args],
                            stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True,
                            preexec_fn=_sigint_default)
    assert proc.stderr is not None
    lines: list[str] = []
    try:
        for line in proc.stderr:
            lines.append(line.rstrip("\n"))
            m = _STATUS.search(line)
            if m is not None and m.group(4) == phase:
                time.sleep(after_s)
                proc.send_signal(signal.SIGINT)
                break
        else:
            pytest.fail(f"no {phase} status line: {lines}")
        lines += proc.stderr.read().splitlines()
        rc = proc.wait(60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return rc, lines, out


def _texts(tlog: Path) -> list[str]:
    log = mavutil.mavlink_connection(str(tlog))
    out = []
    while (m := log.recv_match(type="STATUSTEXT")) is not None:
        out.append(link.statustext_str(m))
    return out


def _scenario_rows(tlog: Path) -> list[float]:
    """The scenario time of each of the tlog's SMC rows (DEBUG_FLOAT_ARRAY) of the scored
    phase, in order."""
    log = mavutil.mavlink_connection(str(tlog))
    out = []
    while (m := log.recv_match(type="DEBUG_FLOAT_ARRAY")) is not None:
        v = link.smc_values(m)
        if v is not None and v["phase"] == PHASES["scenario"]:
            out.append(v["t_s"])
    return out


def _status_lines(lines: list[str]) -> list[tuple[float, str, str]]:
    found = [_STATUS.search(x) for x in lines]
    return [(float(m.group(1)), m.group(2), m.group(4)) for m in found if m is not None]


def test_interrupted_during_landing_writes_the_finished_scored_phase(tmp_path):
    """GIVEN a flight whose scored phase has ended WHEN Ctrl-C comes during the landing THEN it
    exits 130 saying so, and writes metrics.json (scenario_completed true) and the figures;
    the tlog has "SMC end". The status lines label flight and scenario time: t_flight grows
    through every phase, t_scenario is the scenario clock (its duration in the landing)."""
    rc, lines, out = _interrupt_in(tmp_path, 2.0, "landing", 0.3)
    assert rc == 130, lines
    assert "smc-offboard: interrupted; asked the autopilot to land" in lines
    assert not any("Traceback" in x for x in lines)
    m = json.loads((out / "metrics.json").read_text())
    assert m["scenario_completed"] is True and m["completed"] is True
    assert m["duration_s"] == pytest.approx(2.0, abs=0.011)
    assert m["output"] == "actuator" and "1.13" in m["output_reason"]
    for name in ("trajectory_3d", "errors", "controls", "sliding"):
        assert (out / f"{name}.png").stat().st_size > 10_000, name
    texts = _texts(out / "flight.tlog")
    assert any(t.startswith(START_PREFIX) for t in texts) and END_TEXT in texts
    status = _status_lines(lines)
    phases = [p for _, _, p in status]
    assert phases[0] == "prestream" and "scenario" in phases and phases[-1] == "landing"
    assert [t for t, _, _ in status] == sorted(t for t, _, _ in status)
    assert all(sc == "-" for _, sc, p in status if p in ("prestream", "arm", "mode"))
    assert [float(sc) for _, sc, p in status if p == "landing"] == [2.0]
    assert status[-1][0] > 2.0  # t_flight: past the scenario, not reset by it


def test_interrupted_mid_scenario_marks_the_scored_phase_incomplete(tmp_path):
    """GIVEN a flight in its scored phase WHEN Ctrl-C comes THEN it exits 130, metrics.json
    says scenario_completed false and covers the part flown, and the tlog has "SMC start",
    "SMC aborted: interrupted ..." and no "SMC end"."""
    rc, lines, out = _interrupt_in(tmp_path, 20.0, "scenario", 1.0, "--no-figures")
    assert rc == 130, lines
    assert any("scored phase incomplete" in x for x in lines), lines
    m = json.loads((out / "metrics.json").read_text())
    assert m["scenario_completed"] is False and m["completed"] is False
    assert 0.5 < m["duration_s"] < 10.0
    texts = _texts(out / "flight.tlog")
    assert any(t.startswith(START_PREFIX) for t in texts)
    assert END_TEXT not in texts
    assert any(t.startswith("SMC aborted: interrupted at t=") for t in texts), texts
    # Ctrl-C leaves every logged row in the tlog
    rows = _scenario_rows(out / "flight.tlog")
    scored = np.load(out / "history.npz")["t_s"]
    assert len(rows) == len(scored) > 50
    assert rows == pytest.approx(list(scored), abs=1e-5)
