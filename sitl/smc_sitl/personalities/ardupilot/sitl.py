"""The SITL as ArduCopter, composed of its parts: link 0 a TCP server (SERIAL0, MAV1_*), the
``--out`` UDP links MAV2_, MAV3_, then a ``--serial`` link (the next MAVn_,
:class:`smc_sitl.mavlink_serial.SerialLink`); the clock starts when the first TCP client
connects or the first bytes come on the serial link (ArduPilot SITL waits for its SERIAL0
client); the EKF's timeline (SIM_BOOT_S, SIM_EKF_ORIGIN_S, SIM_EKF_WARMUP_S) decides what is
sent and what may arm."""

from __future__ import annotations

import select
from collections.abc import Sequence
from pathlib import Path

from smc_offboard.conditions import IDEAL, Conditions
from smc_offboard.core.params import PARAMS_DIR, VehicleParams
from smc_offboard.model.dynamics import State
from smc_offboard.sim.disturbances import DisturbanceFn
from smc_sitl.clock import Pacer
from smc_sitl.config import SitlConfig
from smc_sitl.loops import Loops
from smc_sitl.mavlink_link import Link, TcpLink
from smc_sitl.mavlink_serial import SerialLink, attach_serial
from smc_sitl.personalities.ardupilot.commander import ArduCopterCommander
from smc_sitl.personalities.ardupilot.ekf import EkfTimeline
from smc_sitl.personalities.ardupilot.flight import ArduCopterFlight, make_atc
from smc_sitl.personalities.ardupilot.params import ArduCopterParams, ArduParamTable, sitl_config
from smc_sitl.personalities.ardupilot.personality import ArduCopter
from smc_sitl.personalities.ardupilot.service import ArduService
from smc_sitl.personalities.px4 import NavSpeeds
from smc_sitl.server import Sitl, make_plant
from smc_sitl.service import COUNTERS
from smc_sitl.vehicle import Vehicle


class ArduVehicle(Vehicle):
    """The shared vehicle with ArduCopter's navigator speeds; its parameters act through
    :class:`ArduParamTable` and the loops' configuration, not PX4's extra parameters."""

    params: ArduParamTable  # type: ignore[assignment]  # the same get/set/names, not a subclass

    def apply_extra_params(self) -> None:
        """ArduCopter has none of PX4's (no MPC_THR_HOVER, CAL_*_ID, board rotation)."""

    def nav_speeds(self) -> NavSpeeds:
        a = self.params.ap
        cruise = (a.rtl.speed_cm_s or a.wpnav.speed_cm_s) / 100.0
        return NavSpeeds(cruise, a.wpnav.speed_up_cm_s / 100.0, a.wpnav.speed_dn_cm_s / 100.0,
                         a.wpnav.speed_up_cm_s / 100.0, a.land.speed_cm_s / 100.0,
                         a.wpnav.radius_cm / 100.0, a.rtl.alt_cm / 100.0,
                         a.rtl.alt_final_cm / 100.0, a.rtl.loit_time_ms / 1000.0)


class ArduLoops(Loops):
    """The clock as ArduPilot SITL's: nothing runs before a client is there."""

    service: ArduService

    def wait_for_client(self) -> bool:
        """Block until the TCP client connects or bytes come on a serial link ("Waiting for
        connection", as ArduPilot SITL before it boots; what came is served by the loop);
        False if stopped meanwhile."""
        tcp = self.service.tcp
        serial = [lk.fileno() for lk in self.service.links if isinstance(lk, SerialLink)]
        while not self.stop and tcp.client is None:
            try:
                ready, _, _ = select.select([tcp.server.fileno(), *serial], [], [], 0.2)
            except InterruptedError:
                continue
            if set(ready) & set(serial):
                break
            tcp._accept()
        return not self.stop

    def run_realtime(self, speed: float = 1.0, duration_s: float | None = None,
                     spin_us: float | None = None) -> Pacer | None:
        if not self.wait_for_client():
            return None
        return super().run_realtime(speed, duration_s, spin_us)

    def run_lockstep(self, duration_s: float | None = None) -> None:
        """Lockstep from the first client on: the clock stands still until that client's first
        target and then steps with each (the EKF warms up in the client's steps), so that no
        event's simulated time depends on how long the client took to send its first target."""
        if self.wait_for_client():
            super().run_lockstep(duration_s)


class ArduPilotSitl(Sitl):
    """The SITL as ArduCopter (see the module); guided targets, modes, commands and parameters
    by ArduCopter's rules (:class:`ArduService`)."""

    service: ArduService

    def __init__(self, cfg: SitlConfig, vehicle: VehicleParams, plant_vehicle: VehicleParams,
                 disturbance: DisturbanceFn, tcp_bind: tuple[str, int],
                 outs: Sequence[tuple[str, int]], x0: State, *, ap: ArduCopterParams,
                 params_dir: Path = PARAMS_DIR, signing_key: bytes | None = None,
                 airborne: bool = False, lockstep: bool = False,
                 lockstep_steps: int | None = None, conditions: Conditions = IDEAL,
                 conditions_source: str = "", serial: tuple[str, int] | None = None) -> None:
        pers = ArduCopter()
        cfg = sitl_config(cfg, ap)
        clock, cond, plant = make_plant(cfg, plant_vehicle, disturbance, x0, airborne,
                                        conditions, conditions_source)
        counters = dict.fromkeys(COUNTERS, 0)
        atc, gains = make_atc(params_dir, vehicle)
        table = ArduParamTable(ap, vehicle, counters, gains)
        #: --spawn scenario: the vehicle is flying already, its EKF long warm
        ekf = EkfTimeline(warm=airborne)
        commander = ArduCopterCommander(cfg, pers, clock, table, ekf, armed=airborne)
        flight = ArduCopterFlight(cfg, vehicle, table, clock, commander, atc)
        v = ArduVehicle(cfg, vehicle, pers, clock, cond, plant, commander, flight,  # type: ignore[arg-type]
                        table)  # type: ignore[arg-type]
        sysid, compid = cfg.link.system_id, cfg.link.component_id
        udp = [Link(f"mav{i + 2}", (tcp_bind[0], 0), out, sysid, compid, signing_key,
                    link_id=i) for i, out in enumerate(outs)]
        tcp = TcpLink("mav1", tcp_bind, sysid, compid, signing_key)
        service = ArduService(v, tcp, udp, counters, ekf, lockstep=lockstep,
                              lockstep_steps=lockstep_steps)
        commander.on_armed = service.on_armed
        self.assemble(service, ArduLoops)
        self.tcp = tcp
        if serial is not None:  # SERIALn as MAVLink: the next MAVn_ stream groups
            attach_serial(service, serial, lockstep=lockstep, signing_key=signing_key,
                          profile=f"mav{len(service.links) + 1}")

    def step(self) -> None:
        self.service.timeline()
        super().step()
