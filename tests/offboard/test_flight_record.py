"""The offboard's log row: each DEBUG_FLOAT_ARRAY value under its SMC_FIELDS name."""

from __future__ import annotations

from typing import Any

import pytest

from smc_offboard.core.types import Command, ControlStatus, Reference, VehicleState
from smc_offboard.offboard.flight_record import FlightRecord
from smc_offboard.offboard.outputs import AttitudeSetpoint
from smc_offboard.offboard.telemetry import TruthTracker
from smc_offboard.wire import link
from smc_offboard.wire.log_schema import PHASES


class _Port:
    """What FlightRecord uses of a MavlinkPort: the log-only messages, packed and parsed back."""

    def __init__(self) -> None:
        self.packer = link.packer()
        self.parser = link.packer()
        self.logged: list[Any] = []

    def log_only(self, msg: Any) -> None:
        buf = link.pack(self.packer, msg).get_msgbuf()
        self.logged.extend(self.parser.parse_buffer(bytes(buf)) or ())

    def log_smc(self, time_usec: int, data: Any) -> None:
        self.logged.extend(self.parser.parse_buffer(link.smc_frame(self.packer, time_usec,
                                                                   data)) or ())


def test_each_logged_value_sits_under_its_own_name() -> None:
    """GIVEN a step whose every quantity has a distinct value WHEN it is logged THEN the
    DEBUG_FLOAT_ARRAY read back by name gives each quantity (float32), the phase's code too."""
    port = _Port()
    record = FlightRecord(port, 0.004)  # type: ignore[arg-type]
    s = VehicleState(12.5, (1.0, 2.0, 3.0), (4.0, 5.0, 6.0), (0.07, 0.08, 0.09),
                     (0.10, 0.11, 0.12))
    ref = Reference((13.0, 14.0, 15.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.16)
    status = ControlStatus((21.0, 22.0, 23.0, 24.0), (31.0, 32.0, 33.0, 34.0),
                           (41.0, 42.0, 43.0, 44.0), (51.0, 52.0, 53.0, 54.0),
                           (61.0, 62.0, 63.0, 64.0), (0.17, 0.18, 0.0))
    cmd = Command(19.0, (0.5, 0.6, 0.7))
    sp = AttitudeSetpoint(0, (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.5, True)
    record.log_internals(s, 2.5, ref, cmd, status, sp, "scenario", TruthTracker(), (0, 0, 0))
    (msg,) = port.logged
    v = link.smc_values(msg)
    assert v is not None
    expected = {"t_s": 2.5, "phase": PHASES["scenario"], "x": 1.0, "y": 2.0, "z": 3.0,
                "vx": 4.0, "vy": 5.0, "vz": 6.0, "phi": 0.07, "theta": 0.08, "psi": 0.09,
                "p": 0.10, "q": 0.11, "r": 0.12, "x_ref": 13.0, "y_ref": 14.0, "z_ref": 15.0,
                "psi_ref": 0.16, "phi_ref": 0.17, "theta_ref": 0.18, "thrust_n": 19.0,
                "tau_x_nm": 0.5, "tau_y_nm": 0.6, "tau_z_nm": 0.7, "saturated": 1.0,
                "sigma_z": 21.0, "sigma_psi": 24.0, "e_phi": 32.0, "edot_theta": 43.0,
                "ueq_z": 51.0, "usw_psi": 64.0}
    for name, want in expected.items():
        assert v[name] == pytest.approx(want, rel=1e-6), name
    assert msg.time_usec == 12_500_000
