"""What an offboard flight leaves behind: STATUSTEXT lines and the controller's internals in the
``.tlog``, the scored rows (telemetry and, from a simulator, the truth), the live status line,
the link's counts and the :class:`FlightResult`.

Ground truth: a simulator that answers the request for HIL_STATE_QUATERNION (PX4 SITL does, a
real vehicle does not) gives the true state; the scored rows are then the truth at each
control step's telemetry time (the law still sees only telemetry). When the telemetry equals
that truth to the truth's resolution at every scored step (HIL_STATE_QUATERNION's position
is quantised to 1e-7 deg, 1.1 cm; an exact estimate's telemetry is finer), the telemetry rows
are scored, checked against it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from smc_offboard.core.history import Recorder
from smc_offboard.core.types import Command, ControlStatus, Reference, Vec3, VehicleState
from smc_offboard.offboard.outputs import Setpoint
from smc_offboard.offboard.port import MavlinkPort
from smc_offboard.offboard.telemetry import LinkStats, TruthTracker
from smc_offboard.wire import link
from smc_offboard.wire.log_schema import PHASE_BEFORE_TAKEOFF, PHASES

#: What the metrics are computed on (metrics.json ``truth``).
TRUTH_HIL, TRUTH_TELEMETRY = "HIL_STATE_QUATERNION", "telemetry"


@dataclass
class FlightResult:
    """``history``: the scored rows, on ``truth`` (TRUTH_HIL or TRUTH_TELEMETRY);
    ``telemetry_history``: the same steps as the controller saw them; ``truth_check``: what
    the telemetry was checked against when it is scored as the truth; ``output`` and
    ``output_reason``: the output path flown and why; ``autopilot_version``: what
    AUTOPILOT_VERSION said (None: not asked or no answer); ``calibration``: what was read from
    the autopilot and applied (rates / attitude outputs, else None); ``anchor_enu_m``: the
    take-off point in the autopilot's local frame (None without a take-off);
    ``envelope_breach``: the limit that handed the vehicle back; ``shadow``: ``--shadow``."""

    history: dict[str, Any]
    scenario_completed: bool
    wall_s: float
    link_stats: dict[str, Any] = field(default_factory=dict)
    truth: str = TRUTH_TELEMETRY
    truth_check: str | None = None
    telemetry_history: dict[str, Any] | None = None
    output: str = ""
    output_reason: str = ""
    autopilot_version: str | None = None
    calibration: dict[str, Any] | None = None
    anchor_enu_m: tuple[float, float, float] | None = None
    #: metrics.json ``envelope_breach`` (None: none)
    envelope_breach: dict[str, Any] | None = None
    #: ``--shadow``: the law's would-be commands and the autopilot's per scored step
    #: (``columns``) and the go / no-go (``summary``)
    shadow: dict[str, Any] | None = None


def matches_truth(s: VehicleState, truth: VehicleState) -> bool:
    """``s`` equals ``truth`` to HIL_STATE_QUATERNION's resolution (half a quantum of position
    and velocity; attitude and rates to float32 precision)."""
    xy = 0.5 * link.HIL_LAT_RESOLUTION_M + 1e-6
    lim = (xy, xy, 0.5 * link.HIL_ALT_RESOLUTION_M + 1e-6)
    v = 0.5 * link.HIL_VEL_RESOLUTION_M_S + 1e-6
    for a, b, tol in zip(s.pos_enu_m, truth.pos_enu_m, lim, strict=True):
        if not abs(a - b) <= tol:
            return False
    if not all(abs(a - b) <= v for a, b in zip(s.vel_enu_m_s, truth.vel_enu_m_s, strict=True)):
        return False
    ea, eb = s.euler_rad, truth.euler_rad
    if not (abs(ea[0] - eb[0]) <= 1e-5 and abs(ea[1] - eb[1]) <= 1e-5
            and abs(math.remainder(ea[2] - eb[2], math.tau)) <= 1e-5):
        return False
    return all(abs(a - b) <= 1e-5 * (1.0 + abs(b))
               for a, b in zip(s.rates_flu_rad_s, truth.rates_flu_rad_s, strict=True))


def link_stats(st: LinkStats) -> dict[str, Any]:
    """metrics.json ``link``: what came, what was lost or rejected."""
    return {"messages_received": st.total, "messages_lost": st.lost,
            "loss_fraction": st.loss_fraction, "telemetry_rejected": st.rejected}


def status_text(t_flight: float, t_scenario: float | None, duration_s: float, mode: str,
                armed: bool, phase: str, error_m: float) -> str:
    """The live status line; ``t_scenario`` None before the scored phase (shown as ``-``)."""
    t_sc = f"{'-':>6}" if t_scenario is None else f"{t_scenario:6.2f}"
    return (f"t_flight={t_flight:7.2f} s  t_scenario={t_sc}/{duration_s:g} s  "
            f"{mode:<12} {'armed' if armed else 'disarmed':<8} {phase:<9} "
            f"|e_pos|={error_m:.3f} m")


class FlightRecord:
    """The ``.tlog`` text and internals, the scored rows and the status line of one flight.

    ``status_line(text, keep)``: the live status, ``keep`` when the phase changed (the line of
    the phase that ended stays); ``notify``: one-off lines (also with --quiet)."""

    def __init__(self, port: MavlinkPort, period_s: float,
                 status_line: Callable[[str, bool], None] | None = None,
                 notify: Callable[[str], None] | None = None) -> None:
        self.port = port
        self.period = period_s
        self.status_line = status_line
        self.notify = notify
        self.recorder = Recorder()
        self.truth_recorder = Recorder()
        self.telemetry_is_truth = True
        self.last_error = 0.0
        self.warnings: list[str] = []
        self._next_status = -math.inf
        self._status_phase = ""

    # ------------------------------------------------------------------ tlog text
    def log_text(self, text: str) -> None:
        """A STATUSTEXT into the log only; MAVLink 2 chunks when longer than 50 bytes."""
        for msg in link.statustext_chunks(self.port.packer, link.MAV_SEVERITY_INFO, text):
            self.port.log_only(msg)

    def say(self, text: str) -> None:
        """One line on stderr and ``SMC: text`` in the log."""
        if self.notify is not None:
            self.notify(text)
        self.log_text(f"SMC: {text}")

    def warn(self, text: str) -> None:
        """One clear line on stderr (also with --quiet) and in the log; kept for metrics.json."""
        self.warnings.append(text)
        if self.notify is not None:
            self.notify(f"warning: {text}")
        self.log_text(f"SMC warning: {text}")

    # ------------------------------------------------------------------ rows
    def log_internals(self, s: VehicleState, t_ref: float, ref: Reference, cmd: Command,
                      status: ControlStatus, sp: Setpoint, phase: str, truth: TruthTracker,
                      truth_anchor: Vec3) -> None:
        """One control step into the log (DEBUG_FLOAT_ARRAY); in the scenario also a scored
        row, with the truth at the step's time (relative to ``truth_anchor``) when it came."""
        row = (t_ref, *s.pos_enu_m, *s.vel_enu_m_s, *s.euler_rad, *s.rates_flu_rad_s,
               *ref.pos_enu_m, ref.yaw_rad, status.attitude_ref_rad[0],
               status.attitude_ref_rad[1], cmd.thrust_n, *cmd.torque_flu_nm,
               1.0 if sp.clipped else 0.0, *status.sigma, *status.error, *status.error_rate,
               *status.u_eq, *status.u_sw)
        self.port.log_smc(  # SMC_FIELDS: the row with the phase second
            int(s.t_s * 1e6), (t_ref, PHASES.get(phase, PHASE_BEFORE_TAKEOFF), *row[1:]))
        if phase != "scenario":
            truth.settle()  # the samples deferred during the step, off its path
            return
        self.recorder.append(row)
        self.last_error = math.dist(s.pos_enu_m, ref.pos_enu_m)
        seen = truth.at(s.t_s, 1.5 * self.period)
        if seen is None:
            return
        p = seen.pos_enu_m
        seen = VehicleState(seen.t_s, (p[0] - truth_anchor[0], p[1] - truth_anchor[1],
                                       p[2] - truth_anchor[2]), *seen[2:])
        self.truth_recorder.append((t_ref, *seen.pos_enu_m, *seen.vel_enu_m_s,
                                    *seen.euler_rad, *seen.rates_flu_rad_s, *row[13:]))
        if self.telemetry_is_truth and not matches_truth(s, seen):
            self.telemetry_is_truth = False

    def scored_steps(self) -> int:
        """Control steps recorded in the scored phase so far."""
        return len(self.recorder.rows)

    def result(self, completed: bool, wall_s: float, stats: dict[str, Any]) -> FlightResult:
        """The scored rows so far: on the truth when it came for (nearly) every scored step,
        else on the telemetry."""
        tel = self.recorder.arrays()
        n_tel, n_truth = len(self.recorder.rows), len(self.truth_recorder.rows)
        if n_truth < 2 or n_truth < 0.9 * n_tel:
            return FlightResult(tel, completed, wall_s, stats)
        if self.telemetry_is_truth and n_truth == n_tel:
            return FlightResult(tel, completed, wall_s, stats, TRUTH_TELEMETRY, TRUTH_HIL, tel)
        return FlightResult(self.truth_recorder.arrays(), completed, wall_s, stats, TRUTH_HIL,
                            None, tel)

    # ------------------------------------------------------------------ status line
    def show_status(self, now: float, phase: str, text: Callable[[], str]) -> None:
        """The status line at each phase change and every 0.5 s."""
        if self.status_line is None:
            return
        changed = phase != self._status_phase
        if not changed and now < self._next_status:
            return
        self._next_status = now + 0.5
        self._status_phase = phase
        self.status_line(text(), changed)


__all__ = ["TRUTH_HIL", "TRUTH_TELEMETRY", "FlightRecord", "FlightResult", "link_stats",
           "matches_truth", "status_text"]
