"""The clock of the SITL: free-running real time, or lockstep (simulated time advances with the
accepted setpoints); inbound messages are served between plant periods."""

from __future__ import annotations

import select
import time
from collections.abc import Callable

from smc_sitl.clock import Pacer
from smc_sitl.mavlink_link import Link
from smc_sitl.service import MavlinkService
from smc_sitl.status import Event, Severity


class Loops:
    """Runs ``step`` (one plant period of the whole vehicle) until :attr:`stop`:
    :meth:`run_realtime` or :meth:`run_lockstep`."""

    def __init__(self, service: MavlinkService, step: Callable[[], None]) -> None:
        self.service = service
        self.vehicle = service.vehicle
        self.step = step
        self.stop = False

    @property
    def idle(self) -> bool:
        """Disarmed on the ground (not held in a test stand): nothing needs precise time."""
        v = self.vehicle
        return not v.commander.armed and v.plant.on_ground and not v.plant.pinned

    def wait_io(self, timeout_s: float, spin_s: float = 0.0) -> None:
        """Serve what arrives within ``timeout_s``; in real time, not much beyond it. The first
        ``spin_s`` of the wait polls instead of sleeping (low latency, one busy core)."""
        links = self.service.links
        try:
            ready = self._poll_links(min(spin_s, timeout_s))
            if not ready:
                ready, _, _ = select.select(links, [], [], max(timeout_s - spin_s, 0.0))
        except InterruptedError:
            return
        until = None if self.service.lockstep else time.perf_counter() + max(timeout_s, 0.0)
        for link in ready:
            self.service.serve(link, until)
        if ready:
            self.service.flush()

    def _poll_links(self, spin_s: float) -> list[Link]:
        """Links with input, polled without sleeping for up to ``spin_s``."""
        end = time.perf_counter() + spin_s
        while True:
            ready, _, _ = select.select(self.service.links, [], [], 0.0)
            if ready or time.perf_counter() >= end:
                return ready

    def run_realtime(self, speed: float = 1.0, duration_s: float | None = None,
                     spin_us: float | None = None) -> Pacer | None:
        """Free-running at ``speed`` x real time until :attr:`stop` (or ``duration_s``).

        Armed or off the ground, each step starts on its deadline (the last ``spin_us``
        polled: precise, one busy core). Disarmed on the ground, nothing there needs a precise
        period: it sleeps, and runs the steps that are due in bursts every ``SIM_IDLE_PACE``
        (input is still served as it arrives; stream stamps stay in simulated time)."""
        rates = self.vehicle.cfg.rates
        spin = rates.rt_spin_us if spin_us is None else spin_us
        pacer = Pacer(rates.dt_s, speed, spin_s=spin * 1e-6)
        self.service.heartbeat()
        self.service.flush()
        pacer.start()
        end_us = None if duration_s is None else int(duration_s * 1e6)
        idle_pace = rates.idle_pace_s
        clock = self.vehicle.clock
        while not self.stop and (end_us is None or clock.t_us < end_us):
            if self.idle:
                pacer.spin_s = 0.0
                pacer.wait(self.wait_io, idle_pace)
            else:
                pacer.spin_s = spin * 1e-6
                pacer.wait(self.wait_io)
            self.step()
        return pacer

    def _client_gone(self, now: float) -> bool:
        """The client that stepped the lockstep clock is gone: its socket is closed (the
        ICMP port unreachable of what we sent came back), or nothing at all (setpoints,
        HEARTBEATs) has come from it for ``SIM_LS_STALL_T`` wall seconds."""
        link = self.service.stepper
        if link is None:
            return False
        return link.peer_gone or now - link.last_rx_s >= self.vehicle.cfg.rates.lockstep_stall_s

    def run_lockstep(self, duration_s: float | None = None) -> None:
        """Simulated time advances only with accepted setpoints; while none arrive, a heartbeat
        every ``idle_heartbeat_s`` of wall time lets clients find the vehicle.

        The clock never runs on by itself while the client that steps it is there, however
        slowly it steps (a loaded machine, a debugger): lockstep runs do not depend on wall
        time. A vehicle does not freeze in the air when its offboard computer dies, though:
        if it is armed, has had setpoints, and that client is gone (:meth:`_client_gone`), it
        runs in real time (so ``COM_OF_LOSS_T`` and the other failsafes act) until a setpoint
        comes again."""
        svc, v = self.service, self.vehicle
        svc.heartbeat()
        svc.flush()
        idle = v.cfg.link.idle_heartbeat_s
        last_step, last_hb = v.clock.steps, time.monotonic()
        pacer: Pacer | None = None
        end_us = None if duration_s is None else int(duration_s * 1e6)
        while not self.stop and (end_us is None or v.clock.t_us < end_us):
            now = time.monotonic()
            if (v.commander.armed and svc.setpoints_received and not v.plant.pinned
                    and self._client_gone(now)):
                if pacer is None:
                    pacer = Pacer(v.cfg.rates.dt_s, spin_s=v.cfg.rates.rt_spin_us * 1e-6)
                    v.commander.events.append(Event(
                        Severity.WARNING, "Lockstep: offboard client gone, real time"))
                n_sp = svc.setpoints_received
                pacer.wait(self.wait_io)
                if svc.setpoints_received == n_sp:
                    self.step()
                last_step, last_hb = v.clock.steps, time.monotonic()
                continue
            pacer = None
            self.wait_io(max(0.0, min(last_hb + idle - now, 0.2)),
                         v.cfg.rates.lockstep_spin_us * 1e-6)
            now = time.monotonic()
            if v.clock.steps != last_step:
                last_step, last_hb = v.clock.steps, now
            elif now - last_hb >= idle:
                svc.heartbeat()
                svc.mission_tick()
                svc.flush_events()
                svc.flush()
                last_hb = now
