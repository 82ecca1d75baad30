"""ArduCopter's EKF timeline as the shared log has it: booted at SIM_BOOT_S ("ArduPilot
Ready"), an origin at SIM_EKF_ORIGIN_S ("EKF3 IMU0 origin set": GPS_GLOBAL_ORIGIN and
HOME_POSITION), a position estimate at SIM_EKF_WARMUP_S ("EKF3 IMU0 is using GPS")."""

from __future__ import annotations

from smc_sitl.personalities.ardupilot.params import Ekf
from smc_sitl.status import Event, Severity


class EkfTimeline:
    """What the EKF has so far; a vehicle spawned in flight (``warm``) has it all at boot."""

    def __init__(self, warm: bool = False) -> None:
        self.booted = False
        self.origin_set = False
        self.position_ok = False
        self.warm = warm

    def update(self, t: float, e: Ekf, field_elevation_m: float, events: list[Event]) -> bool:
        """Advance to simulated time ``t`` (the STATUSTEXTs go to ``events``); whether the
        origin has just been set."""
        origin_now = False
        if not self.booted and t >= e.boot_s:
            self.booted = True
            for text in ("ArduPilot Ready", "EKF3 IMU0 initialised", "AHRS: EKF3 active",
                         "EKF3 IMU0 tilt alignment complete"):
                events.append(Event(Severity.INFO, text))
        if not self.origin_set and (t >= e.origin_s or self.warm) and self.booted:
            self.origin_set = origin_now = True
            events.append(Event(Severity.INFO, "EKF3 IMU0 origin set"))
            events.append(Event(Severity.INFO,
                                f"Field Elevation Set: {round(field_elevation_m):.0f}m"))
        if not self.position_ok and (t >= e.warmup_s or self.warm) and self.origin_set:
            self.position_ok = True
            events.append(Event(Severity.INFO, "EKF3 IMU0 is using GPS"))
        return origin_now
