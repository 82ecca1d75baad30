"""Realistic conditions in the SITL: :mod:`smc_offboard.conditions` (one definition with
``smc-sim``) applied where this flight controller meets them, in simulated time.

* Environment -> plant: :attr:`SitlConditions.world` (wind through rotor drag, CoG torque,
  battery sag, the real vehicle's mismatch) is stepped by :class:`smc_sitl.plant.Plant`.
* Sensors -> estimate: the true state after every plant step is pushed into the condition's
  :class:`~smc_offboard.conditions.EstimateModel`; its output at the plant rate (the EKF's
  output predictor) is what the inner loops fly on and what the telemetry carries. With
  ``estimate.replay`` that is a recorded flight's error, aligned at this flight's take-off
  (the model sees it in the truth it is pushed: no hook in the personality). The
  landed / ground logic stays on the truth (a real vehicle's contact sensing does not ride on
  the position estimate's noise).
* Link, outbound: the telemetry of a step carries the estimate sampled ``L`` ago, ``L =
  telemetry_latency + U(0, jitter)`` (one draw per step), stamped with its sample time as an
  autopilot stamps a sample; each streamed message is lost with ``loss_fraction`` (it still
  takes a sequence number, so the receiver sees the gap). In lockstep the clock cannot wait
  for a wall-clock delay, so the latency is the sample's age.
* Link, inbound: setpoints go through the condition's setpoint
  :class:`~smc_offboard.conditions.DelayLine` (lost with ``loss_fraction``, or acted on
  ``setpoint_latency + U(0, jitter)`` later; the newest arrived wins).

Every random draw comes from the condition's own seeded streams (``conditions.stream``): the
estimate's, the telemetry link's, the setpoint link's and the wind's, as in ``smc-sim``. Under
``ideal`` nothing here draws or delays, and the SITL behaves exactly as without conditions.
"""

from __future__ import annotations

import math
from collections import deque

from smc_offboard.conditions import Conditions, DelayLine, Realisation
from smc_offboard.core.params import VehicleParams
from smc_offboard.core.types import VehicleState
from smc_offboard.model.dynamics import State, from_vehicle_state, to_vehicle_state
from smc_sitl.setpoints import Setpoint


class SitlConditions:
    """The edges of one SITL run: :meth:`sense` after every plant step (and at boot), then
    :meth:`estimate` for the inner loops, :meth:`sample` and :meth:`lose` for the telemetry,
    :attr:`setpoints` for what arrives."""

    def __init__(self, c: Conditions, model: VehicleParams, dt_us: int,
                 source: str = "") -> None:
        self.conditions = c
        self.dt_us = dt_us
        real = Realisation.build(c, model, dt_us * 1e-6, source)
        self.world = real.world
        self.estimator = real.estimate
        self.setpoints: DelayLine[Setpoint] = real.setpoints
        tel = real.telemetry
        self._rng = tel.rng
        self.latency_us = tel.latency_s * 1e6
        self.jitter_us = tel.jitter_s * 1e6
        self.loss = tel.loss
        est = self.estimator
        #: The estimate is the truth (no noise, bias or lag).
        self.exact = not est.noisy and est.lag_s == 0.0
        #: Telemetry carries an older sample than the step's.
        self.delayed = self.latency_us > 0.0 or self.jitter_us > 0.0
        self.lossy = self.loss > 0.0
        #: The telemetry of a step is the true state of that step (the SITL without conditions).
        self.ideal_edges = self.exact and not self.delayed
        self._keep = math.ceil((self.latency_us + self.jitter_us) / dt_us) + 2
        self._hist: deque[tuple[int, State | VehicleState]] = deque()
        self._latest: VehicleState | None = None
        self.telemetry_sent = 0
        self.telemetry_lost = 0

    def sense(self, t_us: int, x: State) -> None:
        """The true plant state ``x`` at ``t_us``: the estimator's output of that instant."""
        if self.exact:
            if self.delayed:
                self._remember(t_us, tuple(x))
            return
        t = t_us * 1e-6
        self.estimator.push(to_vehicle_state(t, x))
        est = self.estimator.estimate(t)
        self._latest = est
        if self.delayed:
            self._remember(t_us, est)

    def _remember(self, t_us: int, s: State | VehicleState) -> None:
        h = self._hist
        h.append((t_us, s))
        while len(h) > self._keep:
            h.popleft()

    def estimate(self, t_s: float, x: State) -> VehicleState:
        """What the inner loops see at ``t_s`` (``x`` the true state then)."""
        if self._latest is None:
            return to_vehicle_state(t_s, x)
        return self._latest

    def sample(self, now_us: int, x: State) -> tuple[int, State]:
        """(sample time, plant-state tuple) that this step's telemetry carries: the estimate
        of ``L`` ago, ``L = latency + U(0, jitter)`` drawn once (call once per step)."""
        if not self.delayed:
            if self._latest is None:
                return now_us, x
            return now_us, from_vehicle_state(self._latest)
        lag_us = self.latency_us
        if self.jitter_us > 0.0:
            lag_us += self.jitter_us * self._rng.random()
        back = math.ceil(lag_us / self.dt_us - 1e-9)
        h = self._hist
        if not h:
            return now_us, x
        t_us, s = h[max(0, len(h) - 1 - back)]
        return t_us, (from_vehicle_state(s) if isinstance(s, VehicleState) else s)

    def lose(self) -> bool:
        """Whether the link loses the next telemetry message (``loss_fraction``)."""
        self.telemetry_sent += 1
        if self.lossy and self._rng.random() < self.loss:
            self.telemetry_lost += 1
            return True
        return False
