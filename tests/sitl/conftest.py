"""Loopback harness: the SITL as a child process on 127.0.0.1 (see ``sitl_client``)."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from sitl_client import Client, SitlProcess

from smc_offboard.core.params import (
    ArduCopterATCGains,
    VehicleParams,
    load_ardupilot_atc,
    load_vehicle,
)


@pytest.fixture(scope="module")
def gains() -> ArduCopterATCGains:
    """ArduCopter's attitude-controller gains (params/ardupilot.yaml)."""
    return load_ardupilot_atc()


@pytest.fixture(scope="module")
def quad() -> VehicleParams:
    """ArduPilot SITL's quad (params/vehicles/ardupilot-quad.yaml)."""
    return load_vehicle(vehicle="ardupilot-quad")


@pytest.fixture
def start_sitl(lockstep_params: Path) -> Iterator[Callable[..., SitlProcess]]:
    """``start_sitl(*args)``: a running SITL whose two links speak to two fresh clients; a
    lockstep one without ``--params`` of its own gets ``lockstep_params`` (no 2 ms poll for
    each setpoint: the same run, less of a loaded machine's CPU)."""
    running: list[SitlProcess] = []

    def start(*args: str) -> SitlProcess:
        gcs, api = Client("gcs"), Client("api")
        if "--lockstep" in args and "--params" not in args:
            args = ("--params", str(lockstep_params), *args)
        cmd = [sys.executable, "-m", "smc_sitl.cli", "--quiet", "--gcs-port", "0",
               "--api-port", "0", "--gcs-remote", f"127.0.0.1:{gcs.port}", "--api-remote",
               f"127.0.0.1:{api.port}", *args]
        proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
        s = SitlProcess(proc, gcs, api)
        running.append(s)
        for c in (gcs, api):
            hb = c.recv("HEARTBEAT", 15.0)
            assert hb is not None, f"no heartbeat on the {c.name} link"
        return s

    yield start
    errors = []
    for s in running:
        if s.proc.poll() is None:
            s.proc.terminate()
            try:
                s.proc.wait(5)
            except subprocess.TimeoutExpired:
                s.proc.kill()
                s.proc.wait()
        if s.proc.stderr:
            err = s.proc.stderr.read()
            s.proc.stderr.close()
            if "Traceback" in err:
                errors.append(err)
        s.gcs.close()
        s.api.close()
    assert not errors, "SITL printed a traceback:\n" + "\n".join(errors)
