"""The pre-flight checks of an offboard flight, before arming (``smc-offboard --check`` runs
only these): the autopilot's parameters once its address is known (read with the
calibration's, :meth:`PreflightChecks.read_parameters`) (what it does if this
process dies, the vehicle file against it) and, on a serial link, its byte budget; then the
link during the prestream (telemetry rates, TIMESYNC round trip). Each check prints one line
(and logs it); any refusal ends the flight before arming (exit 1), naming every check that
refused.

The link window: in real time :data:`LINK_WINDOW_S` of wall time from the first prestream
step, the rates counted over it, TIMESYNC requests sent through it; in lockstep the prestream
itself, rates over its autopilot time, and no TIMESYNC (the simulator answers a request at
once whatever the link; ArduCopter's steps its clock on one).
"""

from __future__ import annotations

from smc_offboard.core.params import VehicleParams
from smc_offboard.offboard.calibration import limits_from_params, params_for
from smc_offboard.offboard.config import FlightAborted, FlightConfig
from smc_offboard.offboard.parameter_setup import BUDGET_S
from smc_offboard.offboard.parameters import ParamClient
from smc_offboard.offboard.preflight_checks import (
    Verdict,
    check_params,
    link_budget_verdict,
    loss_words,
    rate_verdicts,
    round_trip_verdict,
    vehicle_verdicts,
)
from smc_offboard.offboard.session import Session
from smc_offboard.wire import flight_modes as fm
from smc_offboard.wire import link

LINK_WINDOW_S = 2.0


class PreflightChecks:
    """The checks of one flight; :meth:`check_parameters` first, then the link window."""

    def __init__(self, cfg: FlightConfig, session: Session, vehicle: VehicleParams) -> None:
        self.cfg = cfg
        self.session = session
        self.vehicle = vehicle
        self.verdicts: list[Verdict] = []
        self._start: tuple[float, float, dict[str, int]] | None = None  # wall, autopilot, counts
        self._link_done = False

    def read_parameters(self) -> None:
        """Read the parameters the checks and the calibration need, in one exchange (names
        an autopilot lacks cost one wait, not two)."""
        ses = self.session
        if ses.target is None:
            return
        version = ses.autopilot_version
        names = (*check_params(ses.autopilot, None if version is None else version.minor),
                 *params_for(ses.autopilot))
        params = ses.params = ParamClient(ses.port.send, ses.clock, ses.target,
                                          bytewise=ses.autopilot == fm.MAV_AUTOPILOT_PX4)
        params.read(names)
        ses.exchange(lambda: not params.busy(), BUDGET_S)

    def check_parameters(self) -> None:
        """A serial link's budget; say what a lost offboard does; compare the vehicle file
        with the autopilot (refused beyond 20 %)."""
        ses = self.session
        self.check_link_budget()
        if ses.params is not None:
            values = dict(ses.params.values)
            self._say([loss_words(ses.autopilot, values)])
            self._say(vehicle_verdicts(self.vehicle, self.cfg.vehicle_file,
                                       limits_from_params(ses.autopilot, values)))
        if not self.cfg.check_only:  # a flight stops here; --check goes on to the link
            self._refuse()

    def check_link_budget(self) -> None:
        """On a serial link: the streams and setpoints this flight will send and request
        against what the baud rate carries (network links: nothing to check)."""
        port = self.session.port
        baud = port.serial_baud
        if baud is None:
            return
        self._say([link_budget_verdict(link.serial_device(port.address)[0], baud,
                                       self.cfg.rate_hz, self.session.output or "rates",
                                       port.signed)])

    def start_link_window(self, now: float, t_autopilot: float) -> None:
        """At the first prestream step: counts from here; TIMESYNC requests in real time."""
        if self._start is not None:
            return
        self._start = (now, t_autopilot, dict(self.session.tracker.stats.received))
        if not self.cfg.lockstep:
            self.session.timesync.start()

    def link_checked(self, now: float, t_autopilot: float) -> bool:
        """The link window is over and its checks passed (False while it runs); raises
        FlightAborted when a check refused."""
        if self._link_done:
            return True
        assert self._start is not None
        wall0, ap0, counts0 = self._start
        span = t_autopilot - ap0 if self.cfg.lockstep else now - wall0
        if not self.cfg.lockstep and span < LINK_WINDOW_S:
            return False
        self._link_done = True
        ses = self.session
        counts = ses.tracker.stats.received
        seen = {n: (counts.get(n, 0) - counts0.get(n, 0)) / max(span, 1e-9)
                for n in ("ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED")}
        attitude = max((seen["ATTITUDE"], "ATTITUDE"),
                       (seen["ATTITUDE_QUATERNION"], "ATTITUDE_QUATERNION"))
        window = (f"{span:.1f} s of simulated time (lockstep)" if self.cfg.lockstep
                  else f"{span:.1f} s")
        self._say(rate_verdicts(ses.autopilot, self.cfg.rate_hz, (attitude[1], attitude[0]),
                                seen["LOCAL_POSITION_NED"], window))
        probe = ses.timesync
        probe.stop()
        if self.cfg.lockstep:
            self._say([Verdict("round trip: not measured in lockstep (the simulator waits "
                               "for each setpoint)")])
        else:
            self._say([round_trip_verdict(ses.output or "rates", probe.p50_p99(),
                                          probe.requests)])
        self._refuse()
        return True

    def _refuse(self) -> None:
        """FlightAborted (exit 1) naming every check that refused so far, if any."""
        refused = [v.text.split(":")[0] for v in self.verdicts if v.refused]
        if refused:
            raise FlightAborted(f"pre-flight check refused: {', '.join(refused)}")

    def _say(self, verdicts: list[Verdict]) -> None:
        """Log each line; print it if refused or ``say_passed_checks``."""
        record = self.session.record
        for v in verdicts:
            self.verdicts.append(v)
            text = f"check {'REFUSED' if v.refused else 'ok'}: {v.text}"
            if v.refused or self.cfg.say_passed_checks:
                record.say(text)
            else:
                record.log_text(f"SMC: {text}")


__all__ = ["LINK_WINDOW_S", "PreflightChecks"]
