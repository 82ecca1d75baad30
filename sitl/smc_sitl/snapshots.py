"""The telemetry snapshots the streams encode: the vehicle as its estimator reports it, and the
truth, built once per plant period (:class:`smc_sitl.telemetry.Telemetry`)."""

from __future__ import annotations

import math

from smc_offboard.autopilots.normalisation import normalise
from smc_offboard.core import frames
from smc_offboard.model.dynamics import State, from_vehicle_state, to_vehicle_state
from smc_sitl.autopilot import AutoSub, MainMode
from smc_sitl.telemetry import (
    LANDED_IN_AIR,
    LANDED_LANDING,
    LANDED_ON_GROUND,
    LANDED_TAKEOFF,
    Telemetry,
    battery_state,
)
from smc_sitl.vehicle import Vehicle


class Snapshots:
    """This plant period's telemetry and truth, made on first use; :meth:`clear` when the
    vehicle has moved on (or its home has)."""

    def __init__(self, vehicle: Vehicle, counters: dict[str, int]) -> None:
        self.vehicle = vehicle
        self.counters = counters
        self._telemetry: Telemetry | None = None
        self._truth: Telemetry | None = None

    def clear(self) -> None:
        self._telemetry = self._truth = None

    def telemetry(self) -> Telemetry:
        """What this step's telemetry reports: the estimate sampled ``L`` ago (the truth of
        now without conditions), stamped with its sample time."""
        if self._telemetry is None:
            v = self.vehicle
            t_us, x = v.cond.sample(v.clock.t_us, v.plant.x)
            if v.board_q is not None:
                x = from_vehicle_state(v.board(to_vehicle_state(t_us * 1e-6, x)))
            self._telemetry = self._snapshot(t_us, x)
        return self._telemetry

    def truth(self) -> Telemetry:
        """The true state of now (HIL_STATE_QUATERNION)."""
        if self._truth is None:
            v = self.vehicle
            self._truth = (self.telemetry() if v.cond.ideal_edges and not v.lpos_z_offset
                           else self._snapshot(v.clock.t_us, v.plant.x, truth=True))
        return self._truth

    def _snapshot(self, t_us: int, x: State, truth: bool = False) -> Telemetry:
        v = self.vehicle
        c, p = v.commander, v.plant
        ld = c.land_detector
        if (p.on_ground if ld is None else ld.landed):
            landed = LANDED_ON_GROUND
        elif c.mode == (MainMode.AUTO, AutoSub.TAKEOFF):
            landed = LANDED_TAKEOFF
        elif c.mode == (MainMode.AUTO, AutoSub.LAND):
            landed = LANDED_LANDING
        else:
            landed = LANDED_IN_AIR
        wmax = p.vehicle.omega_max_rad_s
        outs = tuple(math.sqrt(max(s, 0.0)) / wmax for s in p.omega_sq)
        b = v.cfg.battery
        h = v.cfg.home
        current = b.drain_a_per_n * p.input.thrust_n
        return Telemetry(
            t_us, x, p.specific_force_flu, outs,  # type: ignore[arg-type]
            v.flight.target, c.base_mode, c.custom_mode, int(c.system_status), landed,
            battery_state(b.voltage_v, b.capacity_mah, v.consumed_mah, current),
            (h.lat_deg, h.lon_deg, h.alt_m + (0.0 if truth else v.ekf_origin_alt_m)),
            self.counters["SIM_RX_DROPPED"],
            c.armed or not c.arm_check(v.clock.t_s, p.on_ground, v.tilt()),
            v.clock.t_us, frames.enu_to_ned(v.cond.world.wind.enu_m_s),
            pos_target=v.flight.pos_target if c.armed else None,
            sensors_unhealthy=v.sensors_unhealthy, battery_charge_state=v.battery_state,
            lpos_z_offset_m=0.0 if truth else v.lpos_z_offset,
            home_position=v.home_position, command=normalise(v.command, v.flight.fs))
