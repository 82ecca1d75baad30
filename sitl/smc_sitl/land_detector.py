"""PX4's multicopter land detector (1.14 / 1.15): ground contact -> maybe landed -> landed.

Pure state machine over simulated time, no I/O. Sources (PX4-Autopilot):
``src/modules/land_detector/MulticopterLandDetector.cpp`` (the three conditions),
``LandDetector.cpp`` (the order of the hystereses, ``_set_hysteresis_factor``),
``land_detector_params_mc.yaml`` / ``land_detector_params_mc.c`` (LNDMC_* defaults) and
``systemlib/Hysteresis`` (a state turns true after it has been requested for the rise time,
false at once).

* ground contact: thrust below ``MPC_THR_MIN + (hover - MPC_THR_MIN) * 0.3`` (0.6 with a valid
  hover-thrust estimate), |vz| < LNDMC_Z_VEL_MAX (x 2.5 once landed), |v_xy| <= LNDMC_XY_VEL_MAX,
  and, when the vertical speed is controlled (position / velocity modes), a commanded descent
  (trajectory vz >= 1.1 LNDMC_Z_VEL_MAX down) until maybe landed;
* maybe landed: thrust <= 10 % of that range above MPC_THR_MIN with the climb rate controlled,
  else <= MPC_MANTHR_MIN + 0.01 (offboard attitude / rates: the SET_ATTITUDE_TARGET thrust),
  not in free fall (specific force < 2 m/s^2 for 0.3 s), roll-pitch rate < LNDMC_ROT_MAX
  (x 2.5 once landed), and ground contact (held);
* landed: maybe landed (held).

Each stage's rise time is ``LNDMC_TRIG_TIME / 3 * factor``; PX4 uses factor 3 while a range
sensor is observable and its distance invalid (SIH has one: the shared 1.15 SIH logs show 1.0 s
per stage, ground contact -> maybe landed -> landed at 73.43 / 74.43 / 75.43 s). Disarmed, all
three are true.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: PX4 ``FREEFALL_TRIGGER_TIME_US``.
FREEFALL_TRIGGER_S = 0.3
#: Specific force below which PX4 sees free fall (m/s^2).
FREEFALL_ACC = 2.0


@dataclass(frozen=True, slots=True)
class LandDetectorParams:
    """PX4's parameters of the detector, with PX4 1.15's defaults."""

    trig_time_s: float = 1.0        # LNDMC_TRIG_TIME
    z_vel_max_m_s: float = 0.25     # LNDMC_Z_VEL_MAX
    xy_vel_max_m_s: float = 1.5     # LNDMC_XY_VEL_MAX
    rot_max_deg_s: float = 20.0     # LNDMC_ROT_MAX
    thr_min: float = 0.12           # MPC_THR_MIN
    manthr_min: float = 0.08        # MPC_MANTHR_MIN
    hover_thrust: float = 0.5       # MPC_THR_HOVER (or the hover-thrust estimate)
    factor: int = 3                 # hysteresis factor (3: range sensor observable, as SIH)


class Hysteresis:
    """``systemlib::Hysteresis`` with a rise time only (false at once)."""

    def __init__(self, state: bool, rise_s: float) -> None:
        self.state = state
        self.rise_s = rise_s
        self._requested = state
        self._since = 0.0

    def update(self, requested: bool, t: float) -> bool:
        if requested != self.state:
            if requested != self._requested:
                self._requested, self._since = requested, t
        else:
            self._requested = self.state
        if self._requested != self.state and (not self._requested
                                              or t - self._since >= self.rise_s):
            self.state = self._requested
        return self.state


@dataclass(frozen=True, slots=True)
class LandInputs:
    """What the detector reads each cycle (NED speeds, FRD rates)."""

    armed: bool
    thrust: float                    # collective thrust setpoint 0..1 (vehicle_thrust_setpoint)
    vz_m_s: float                    # down
    vxy_m_s: float                   # horizontal speed
    rates_xy_rad_s: float            # |(p, q)|
    specific_force_m_s2: float       # accelerometer norm
    climb_rate_control: bool         # vehicle_control_mode.flag_control_climb_rate_enabled
    vz_sp_m_s: float = math.nan      # trajectory_setpoint vz (down), NaN: none
    hover_estimate_valid: bool = False


class LandDetector:
    """:meth:`update` once per control period; ``landed``, ``maybe_landed``,
    ``ground_contact``, ``freefall`` as PX4 publishes them in ``vehicle_land_detected``."""

    def __init__(self, p: LandDetectorParams | None = None) -> None:
        self.p = p or LandDetectorParams()
        rise = self.p.trig_time_s / 3.0 * self.p.factor
        self._freefall = Hysteresis(False, FREEFALL_TRIGGER_S)
        self._contact = Hysteresis(True, rise)
        self._maybe = Hysteresis(True, rise)
        self._landed = Hysteresis(True, rise)
        self._in_descend = False

    def configure(self, p: LandDetectorParams) -> None:
        """New parameters (a PARAM_SET), keeping the state."""
        self.p = p
        rise = p.trig_time_s / 3.0 * p.factor
        for h in (self._contact, self._maybe, self._landed):
            h.rise_s = rise

    @property
    def landed(self) -> bool:
        return self._landed.state

    @property
    def maybe_landed(self) -> bool:
        return self._maybe.state

    @property
    def ground_contact(self) -> bool:
        return self._contact.state

    @property
    def freefall(self) -> bool:
        return self._freefall.state

    def update(self, t: float, u: LandInputs) -> bool:
        """One cycle (hystereses in PX4's order); returns ``landed``."""
        self._freefall.update(u.specific_force_m_s2 < FREEFALL_ACC, t)
        self._contact.update(self._ground_contact(u), t)
        self._maybe.update(self._maybe_landed(u), t)
        self._landed.update(not u.armed or self._maybe.state, t)
        return self._landed.state

    def _ground_contact(self, u: LandInputs) -> bool:
        p = self.p
        vz_max = p.z_vel_max_m_s * (2.5 if self._landed.state else 1.0)
        vertical = not abs(u.vz_m_s) < vz_max
        horizontal = u.vxy_m_s > p.xy_vel_max_m_s
        share = 0.6 if u.hover_estimate_valid else 0.3
        contact = u.thrust <= p.thr_min + (p.hover_thrust - p.thr_min) * share
        if u.climb_rate_control:
            self._in_descend = math.isfinite(u.vz_sp_m_s) and (
                u.vz_sp_m_s >= 1.1 * p.z_vel_max_m_s)
            if not self._maybe.state and not self._landed.state:
                contact = contact and self._in_descend
        else:
            self._in_descend = False
        return not u.armed or (contact and not horizontal and not vertical)

    def _maybe_landed(self, u: LandInputs) -> bool:
        p = self.p
        if u.climb_rate_control:
            minimum = p.thr_min + (p.hover_thrust - p.thr_min) * 0.1
        else:
            minimum = p.manthr_min + 0.01
        rot_max = math.radians(p.rot_max_deg_s) * (2.5 if self._landed.state else 1.0)
        rotating = u.rates_xy_rad_s > rot_max
        return not u.armed or (u.thrust <= minimum and not self._freefall.state
                               and not rotating and self._contact.state)
