"""The SITL flight controller composed: the vehicle (:mod:`smc_sitl.vehicle`), the MAVLink
service (:mod:`smc_sitl.service`) and the clock (:mod:`smc_sitl.loops`) on one scheduler, in
one thread.

Per plant step (simulated time ``dt``, :meth:`Sitl.step`): the vehicle's period (setpoints,
commander, inner loops, plant, estimator), then every stream due in simulated time on every
link. Inbound messages are handled between steps; in lockstep each accepted setpoint advances
``SIM_LS_STEPS`` steps. What is PX4's is asked of the personality
(:mod:`smc_sitl.personalities.px4`); ArduCopter composes its own parts the same way
(:mod:`smc_sitl.personalities.ardupilot.sitl`).
"""

from __future__ import annotations

from collections.abc import Sequence

from smc_offboard.conditions import IDEAL, Conditions
from smc_offboard.core.params import VehicleParams
from smc_offboard.model.dynamics import State
from smc_offboard.sim.disturbances import DisturbanceFn
from smc_sitl.autopilot import Commander
from smc_sitl.clock import Pacer, SimClock
from smc_sitl.conditions import SitlConditions
from smc_sitl.config import ParamTable, SitlConfig
from smc_sitl.flight import FlightControl
from smc_sitl.loops import Loops
from smc_sitl.mavlink_inbound import Inbound
from smc_sitl.mavlink_link import Link
from smc_sitl.personalities.px4 import PX4
from smc_sitl.plant import Plant
from smc_sitl.service import COUNTERS, MavlinkService
from smc_sitl.streams import LinkSpec
from smc_sitl.telemetry import Telemetry
from smc_sitl.vehicle import Vehicle, hover_throttle


def make_plant(cfg: SitlConfig, plant_vehicle: VehicleParams, disturbance: DisturbanceFn,
               x0: State | Sequence[float], airborne: bool, conditions: Conditions,
               conditions_source: str) -> tuple[SimClock, SitlConditions, Plant]:
    """The simulated clock, the conditions at the edges and the plant they act on (its first
    sample taken)."""
    clock = SimClock(cfg.rates.dt_us)
    cond = SitlConditions(conditions, plant_vehicle, cfg.rates.dt_us, conditions_source)
    plant = Plant(plant_vehicle, disturbance, cfg.rates.dt_s, x0, airborne=airborne,
                  world=cond.world)
    cond.sense(clock.t_us, plant.x)
    return clock, cond, plant


class Sitl:
    """The whole flight controller (PX4); :meth:`run_realtime` or :meth:`run_lockstep`."""

    def __init__(self, cfg: SitlConfig, vehicle: VehicleParams, plant_vehicle: VehicleParams,
                 disturbance: DisturbanceFn, links: list[LinkSpec], x0: State, *,
                 airborne: bool = False, signing_key: bytes | None = None,
                 lockstep: bool = False, lockstep_steps: int | None = None,
                 conditions: Conditions = IDEAL, conditions_source: str = "",
                 personality: PX4 | None = None) -> None:
        pers = personality or PX4(cfg.autopilot.px4_release)
        clock, cond, plant = make_plant(cfg, plant_vehicle, disturbance, x0, airborne,
                                        conditions, conditions_source)
        commander = Commander(cfg, armed=airborne, personality=pers)
        flight = FlightControl(cfg, vehicle)
        counters = dict.fromkeys(COUNTERS, 0)
        hidden = frozenset() if pers.takes_actuator_controls else frozenset({"COM_OBL_ACT"})
        params = ParamTable(cfg, vehicle, counters,
                            pers.extra_params(hover_throttle(plant.vehicle)), hidden)
        sysid, compid = cfg.link.system_id, cfg.link.component_id
        wire = [Link(spec.name, spec.bind, spec.remote, sysid, compid, signing_key,
                     link_id=i) for i, spec in enumerate(links)]
        v = Vehicle(cfg, vehicle, pers, clock, cond, plant, commander, flight, params)
        self.assemble(MavlinkService(v, wire, [spec.profile for spec in links], counters,
                                     lockstep=lockstep, lockstep_steps=lockstep_steps))

    def assemble(self, service: MavlinkService, loops: type[Loops] = Loops) -> None:
        """Put the vehicle, its service and the clock together on :meth:`step`."""
        v = service.vehicle
        self.vehicle, self.service = v, service
        self.personality = v.personality
        self.clock, self.cond, self.plant = v.clock, v.cond, v.plant
        self.commander, self.flight = v.commander, v.flight
        self.links = service.links
        v.publish = service.broadcast
        service.advance = self.step
        self.loops = loops(service, self.step)

    @property
    def stop(self) -> bool:
        """Set to end :meth:`run_realtime` / :meth:`run_lockstep` (a signal handler does)."""
        return self.loops.stop

    @stop.setter
    def stop(self, value: bool) -> None:
        self.loops.stop = value

    def step(self) -> None:
        """One plant period of the whole vehicle: its control and plant, then what it sends."""
        self.vehicle.step()
        self.service.snapshots.clear()
        self.service.after_step()

    def run_realtime(self, speed: float = 1.0, duration_s: float | None = None,
                     spin_us: float | None = None) -> Pacer | None:
        return self.loops.run_realtime(speed, duration_s, spin_us)

    def run_lockstep(self, duration_s: float | None = None) -> None:
        self.loops.run_lockstep(duration_s)

    def close(self) -> None:
        self.service.close()

    def telemetry(self) -> Telemetry:
        """This step's telemetry snapshot."""
        return self.service.snapshots.telemetry()

    def truth(self) -> Telemetry:
        """This step's true state."""
        return self.service.snapshots.truth()

    def _handle(self, link: Link, src_sys: int, src_comp: int, m: Inbound,
                target_system: int = -1) -> None:
        """One inbound message, as if read from ``link``."""
        self.service.handle(link, src_sys, src_comp, m, target_system)
