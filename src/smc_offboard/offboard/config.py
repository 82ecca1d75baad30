"""What an offboard flight is asked to do (:class:`FlightConfig`) and how it stops when it cannot
go on (:class:`FlightAborted`, with the CLI's exit codes)."""

from __future__ import annotations

from dataclasses import dataclass

from smc_offboard.core.params import EnvelopeParams, Scenario

#: Exit codes of a flight (also the CLI's).
EXIT_OK, EXIT_ABORTED, EXIT_USAGE, EXIT_LINK, EXIT_CONTROLLER = 0, 1, 2, 3, 4


class FlightAborted(Exception):
    """The flight could not go on; ``exit_code`` says why in the CLI's terms."""

    def __init__(self, reason: str, exit_code: int = EXIT_ABORTED) -> None:
        super().__init__(reason)
        self.exit_code = exit_code


class NonFiniteCommand(FlightAborted):
    """The law gave a non-finite command (a controller fault, exit 4, unless the envelope
    hands the vehicle back for it)."""

    def __init__(self, t_s: float) -> None:
        super().__init__(f"controller fault: non-finite command at t = {t_s:.3f} s",
                         EXIT_CONTROLLER)
        self.t_s = t_s


@dataclass(frozen=True)
class FlightConfig:
    scenario: Scenario
    controller: str
    output: str | None = None  # None: what the autopilot accepts (autopilot.choose_output)
    rate_hz: float = 250.0
    takeoff: bool = True
    land: bool = True
    lockstep: bool = False
    euler_rates: str = "differentiated"
    heartbeat_timeout_s: float = 10.0
    telemetry_timeout_s: float = 1.0
    version_timeout_s: float = 2.0  # wait for AUTOPILOT_VERSION at most this long
    prestream_s: float = 1.2
    takeoff_speed_m_s: float = 0.5
    settle_s: float = 2.0
    land_timeout_s: float = 60.0
    #: wait this long for the autopilot's position estimate (ArduPilot: EKF origin and home;
    #: arming is refused before) and retry a refused arming within it
    ekf_timeout_s: float = 90.0
    #: ArduPilot without GUID_OPTIONS bit 3: set it (PARAM_SET) and restore it afterwards
    set_guid_options: bool = False
    #: the take-off reference waits while the vehicle lags it by more than this (m, rad)
    takeoff_lag_m: float = 0.5
    takeoff_lag_rad: float = 0.5
    takeoff_yaw_rate_rad_s: float = 0.5
    takeoff_stall_s: float = 30.0  # ... and gives up after waiting this long at a stretch
    #: the take-off climbs this high straight up, heading held, before it moves and turns
    #: towards the scenario's initial state (a vehicle still on the ground, e.g. in
    #: ArduCopter's 2.5 s arming delay, must not be asked to tilt or turn)
    takeoff_climb_m: float = 1.0
    #: ArduCopter with the position output: MAV_CMD_NAV_TAKEOFF to the scenario's start height
    #: first (:mod:`~smc_offboard.offboard.ardupilot_actions`), the climb given this long
    #: (autopilot time, from the command) to get there
    nav_takeoff_timeout_s: float = 30.0
    #: the vehicle file flown, as the pre-flight checks name it
    vehicle_file: str = "vehicle.yaml"
    #: ``--check``: the pre-flight checks only, then stop (nothing armed)
    check_only: bool = False
    #: print the checks that passed too (those refused always are; all go into the log)
    say_passed_checks: bool = True
    #: the flight envelope (None: not checked): a breach hands the vehicle to the
    #: autopilot's position hold (:mod:`~smc_offboard.offboard.envelope`)
    envelope: EnvelopeParams | None = None
    #: after a breach, the hold must show in a HEARTBEAT within this long (autopilot time)
    hold_timeout_s: float = 10.0
    #: ``--shadow``: the autopilot flies the reference (position output); the law runs
    #: beside it and its would-be setpoints are logged (:mod:`~smc_offboard.offboard.shadow`)
    shadow: bool = False
    #: ``--identify``: the law inside the identification excitation
    #: (:class:`~smc_offboard.control.excitation.IdentificationExcitation`)
    identify: bool = False


__all__ = ["EXIT_ABORTED", "EXIT_CONTROLLER", "EXIT_LINK", "EXIT_OK", "EXIT_USAGE",
           "FlightAborted", "FlightConfig", "NonFiniteCommand"]
