"""The autopilot's parameters for an offboard flight (issues 10, 14): before streaming, the
rates and attitude outputs read its hover throttle and limits
(:mod:`~smc_offboard.offboard.calibration`) and hand them to the control loop; on ArduPilot
GUID_OPTIONS is checked (and with ``--set-guid-options`` set, restored afterwards); under the
rates output the law's manifold is kept within what the autopilot's rate loop follows.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

from smc_offboard.control import SlidingModeController
from smc_offboard.control.sosmc_hw import HardwareSOSMC
from smc_offboard.control.surfaces import LinearSurface, SecondOrderSurface
from smc_offboard.core.params import VehicleParams
from smc_offboard.offboard.actions import mode_first
from smc_offboard.offboard.calibration import (
    GUID_THRUST_AS_THRUST,
    Limits,
    calibration_record,
    limits_from_params,
    params_for,
    rate_surface_delta,
    thrust_scale,
)
from smc_offboard.offboard.config import EXIT_USAGE, FlightAborted, FlightConfig
from smc_offboard.offboard.control_loop import ControlLoop
from smc_offboard.offboard.parameters import RETRIES, TIMEOUT_S, ParamClient
from smc_offboard.offboard.session import Session
from smc_offboard.wire import flight_modes as fm

#: How long a read or a set may take: every retry's timeout, and some slack.
BUDGET_S = (RETRIES + 1) * TIMEOUT_S + 0.5


class ParameterSetup:
    """The parameters read (``params_read``), the manifold slopes changed to suit the rate
    loop (``rate_surfaces``) and a parameter set for the flight, to restore."""

    def __init__(self, cfg: FlightConfig, session: Session, control: ControlLoop,
                 vehicle: VehicleParams) -> None:
        self.cfg = cfg
        self.session = session
        self.control = control
        self.vehicle = vehicle
        self.params_read: dict[str, float] = {}
        self.rate_surfaces: list[str] = []  # what _match_rate_loop changed
        self._restore: tuple[str, float] | None = None  # a parameter set by us, old value

    def calibrate(self) -> None:
        """Rates and attitude outputs: read the autopilot's hover throttle and limits, scale
        SET_ATTITUDE_TARGET's thrust to its hover throttle, keep tilt within its limit; on
        ArduPilot check GUID_OPTIONS bit 3 (thrust as thrust)."""
        ses = self.session
        if ses.output not in ("rates", "attitude") or ses.target is None:
            return
        names = params_for(ses.autopilot)
        if ses.params is None:  # (the pre-flight checks read them with theirs)
            ses.params = ParamClient(ses.port.send, ses.clock, ses.target,
                                     bytewise=ses.autopilot == fm.MAV_AUTOPILOT_PX4)
        params = ses.params
        params.read(names)
        ses.exchange(lambda: not params.busy(), BUDGET_S)
        self.params_read = {n: params.values[n] for n in names if n in params.values}
        limits = limits_from_params(ses.autopilot, self.params_read)
        if ses.autopilot == fm.MAV_AUTOPILOT_ARDUPILOTMEGA:
            limits = self._check_guid_options(params, limits)
        scale = thrust_scale(self.vehicle, limits)
        self.control.calibrate(limits, scale, self.params_read)
        if scale.warning is not None:
            ses.record.warn(scale.warning)
        self.control.limit_tilt(limits.tilt_max_rad)
        self._match_rate_loop()

    def _check_guid_options(self, params: ParamClient, limits: Limits) -> Limits:
        """ArduCopter takes SET_ATTITUDE_TARGET's thrust as thrust only with GUID_OPTIONS bit
        3: refuse to fly without it, or (``--set-guid-options``) set it; the limits with it."""
        g = limits.guid_options
        if g is not None and g & GUID_THRUST_AS_THRUST:
            return limits
        what = ("GUID_OPTIONS could not be read" if g is None else
                f"GUID_OPTIONS = {g} has no bit 3 ({GUID_THRUST_AS_THRUST})")
        if not self.cfg.set_guid_options or g is None:
            raise FlightAborted(
                f"{what}: ArduCopter would take SET_ATTITUDE_TARGET's thrust as a climb rate; "
                f"set GUID_OPTIONS to {(g or 0) | GUID_THRUST_AS_THRUST} or pass "
                f"--set-guid-options (set for the flight, restored afterwards)", EXIT_USAGE)
        new = g | GUID_THRUST_AS_THRUST
        params.set("GUID_OPTIONS", float(new))
        self.session.exchange(lambda: not params.busy(), BUDGET_S)
        if params.values.get("GUID_OPTIONS") != float(new):
            raise FlightAborted(f"{what} and setting it to {new} was not confirmed "
                                "(no PARAM_VALUE with the new value)")
        self._restore = ("GUID_OPTIONS", float(g))
        self.params_read["GUID_OPTIONS"] = float(new)
        self.session.record.say(f"GUID_OPTIONS set to {new} (was {g}; restored at the end)")
        return replace(limits, guid_options=new)

    def _match_rate_loop(self) -> None:
        """``rates`` on PX4 1.14+ and ArduPilot: the manifold rates' slope at zero error kept
        within what the autopilot's rate loop is tuned to follow, its attitude gain MC_*_P or
        ATC_ANG_*_P (:func:`rate_surface_delta`; on ArduCopter its own angle loop is
        cancelled, :mod:`~smc_offboard.autopilots.ardupilot_target`). PX4 <= 1.13 (the
        built-in SITL, whose rate loop follows the law's own slope) keeps the law as it is."""
        ses, ctrl = self.session, self.control.ctrl
        if ses.output != "rates" or not mode_first(ses.autopilot, ses.autopilot_version):
            return
        slopes = self.control.limits.attitude_gain
        if isinstance(ctrl, HardwareSOSMC):
            ctrl.follow_rate_loop(slopes, integrates_rates=(
                ses.autopilot == fm.MAV_AUTOPILOT_ARDUPILOTMEGA and self.control.ap_target is None))
            self.rate_surfaces = [f"{a} slope <= {k:g} /s" for a, k in
                                  zip(("phi", "theta", "psi"), slopes, strict=True)
                                  if math.isfinite(k)]
        elif isinstance(ctrl, SlidingModeController):
            self.rate_surfaces = _match_surfaces(ctrl, slopes)
        if self.rate_surfaces:
            ses.record.say("rates: the manifold's slope kept within what the autopilot's rate "
                           f"input follows ({', '.join(self.rate_surfaces)})")

    def restore_parameters(self) -> str | None:
        """Put back a parameter this flight set (also after an abort); what was done, or
        None when there was nothing to restore."""
        params = self.session.params
        if self._restore is None or params is None:
            return None
        name, old = self._restore
        self._restore = None
        params.set(name, old)
        try:
            self.session.exchange(lambda: not params.setting(name), BUDGET_S)
        except (OSError, FlightAborted) as exc:
            return f"could not restore {name} to {old:g}: {exc}"
        if params.values.get(name) == old:
            text = f"{name} restored to {old:g}"
            self.session.record.log_text(f"SMC: {text}")
            return text
        return f"could not restore {name} to {old:g} (not confirmed): set it by hand"

    def calibration(self) -> dict[str, Any] | None:
        """metrics.json ``calibration`` (rates and attitude outputs): the hover throttle and
        limits used, the parameters read, the warnings, the share of rate-limited steps."""
        ctl = self.control
        if ctl.scale is None:
            return None
        lim = ctl.rate_limiter
        return calibration_record(ctl.limits, ctl.scale, self.params_read,
                                  rate_limited_fraction=(lim.limited_steps / lim.steps
                                                         if lim.steps else 0.0),
                                  rate_surfaces=list(self.rate_surfaces),
                                  warnings=list(self.session.record.warnings))


def _match_surfaces(ctrl: SlidingModeController, slopes: tuple[float, float, float]) -> list[str]:
    """A paper law's attitude manifolds flattened to the rate loop's slopes; what changed."""
    surfaces = list(ctrl.surfaces)
    changed = []
    for i, k in zip((1, 2, 3), slopes, strict=True):
        sf = surfaces[i]
        if isinstance(sf, SecondOrderSurface):
            delta = rate_surface_delta(sf.c, sf.delta, k)
            if delta != sf.delta:
                surfaces[i] = SecondOrderSurface(sf.c, delta)
                changed.append(f"{'phi theta psi'.split()[i - 1]} {delta:.3g} rad")
        elif isinstance(sf, LinearSurface) and sf.lam > k:
            surfaces[i] = LinearSurface(k)  # FOSMC: sigma = e' + lambda e
            changed.append(f"{'phi theta psi'.split()[i - 1]} lambda {k:g} /s")
    if changed:
        ctrl.surfaces = tuple(surfaces)
    return changed


__all__ = ["BUDGET_S", "ParameterSetup"]
