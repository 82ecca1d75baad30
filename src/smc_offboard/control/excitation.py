"""System-identification excitation on top of a hover law (no I/O), as ArduPilot's SystemID
mode does it: the law holds the vehicle at a hover point, and per axis in turn (roll, pitch, yaw,
then the collective thrust) a doublet train or a frequency sweep is added to what it commands,
with quiet hover between the axes.

What is added depends on the output the autopilot takes:

* ``actuator``: an angular acceleration (rad/s^2) times the vehicle file's inertia on the torque,
  a vertical acceleration (m/s^2) times its mass on the thrust;
* ``rates``: a body rate (rad/s) on the law's rate command, the thrust as above;
* ``attitude``: an angle (rad) on the law's attitude reference, the thrust as above.

The amplitudes are small (a doublet of 8 rad/s^2 for 0.2 s opens 0.3 rad without feedback;
the hover law closes it to a few degrees); should the vehicle tilt beyond 15 deg all the same,
the excitation stops for the rest of the flight and the law flies alone (SystemID's abort).

The excitation runs on the scenario's clock: the offboard restarts its phase clock (the ``t``
each call gets) at the start of every phase, and the excitation runs in the ``segment``-th
clock after the last :meth:`reset` (1: after the take-off, as ``smc-offboard`` flies from the
ground; 0: a flight that starts at the scenario).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

from smc_offboard.control import Controller
from smc_offboard.core.params import HoverTrajectory, Scenario, VehicleParams
from smc_offboard.core.types import Command, ControlStatus, Reference, VehicleState

AXES = ("roll", "pitch", "yaw", "thrust")
KINDS = ("doublets", "sweep")


@dataclass(frozen=True)
class Burst:
    """One axis's excitation: ``kind`` from ``start_s`` (scenario clock) for ``duration_s``,
    of ``amplitude`` in the output's unit for that axis (see the module docstring)."""

    axis: str
    kind: str
    start_s: float
    duration_s: float
    amplitude: float
    #: doublets: the half-widths (s), each doublet followed by a gap of ``gap_s``;
    #: sweep: (f0 Hz, f1 Hz)
    shape: tuple[float, ...] = (0.2, 0.12, 0.08)
    gap_s: float = 0.6

    def value(self, t: float) -> float:
        """The excitation in [-1, 1] at scenario time ``t`` (0 outside the burst)."""
        tau = t - self.start_s
        if not 0.0 <= tau < self.duration_s:
            return 0.0
        if self.kind == "sweep":
            f0, f1 = self.shape
            k = (f1 - f0) / self.duration_s
            return math.sin(math.tau * (f0 * tau + 0.5 * k * tau * tau))
        for half in self.shape:
            if tau < half:
                return 1.0
            if tau < 2.0 * half:
                return -1.0
            tau -= 2.0 * half + self.gap_s
            if tau < 0.0:
                return 0.0
        return 0.0


def _check_output(output: str) -> None:
    if output not in AMPLITUDES:
        raise ValueError(f"no excitation for output {output!r} (one of "
                         f"{', '.join(AMPLITUDES)})")


def doublets_length(shape: tuple[float, ...], gap_s: float) -> float:
    return sum(2.0 * h + gap_s for h in shape)


#: The excitation stops for good once the vehicle tilts more than this (rad; 15 deg).
MAX_TILT_RAD = math.radians(15.0)

#: Default amplitudes per output: (roll, pitch, yaw, thrust); thrust always in m/s^2.
AMPLITUDES = {"actuator": (8.0, 8.0, 3.0, 1.0), "rates": (0.6, 0.6, 0.5, 1.0),
              "attitude": (0.08, 0.08, 0.15, 1.0)}


def schedule(output: str = "rates", kind: str = "doublets", lead_s: float = 2.0,
             rest_s: float = 1.5, sweep_s: float = 6.0,
             sweep_hz: tuple[float, float] = (0.5, 6.0)) -> tuple[Burst, ...]:
    """Roll, pitch, yaw, thrust in turn after ``lead_s`` of hover, ``rest_s`` of hover after
    each; doublets (0.2, 0.12, 0.08 s half-widths; the thrust's 0.6, 0.3, 0.15 s) or a
    sweep over ``sweep_hz``."""
    _check_output(output)
    if kind not in KINDS:
        raise ValueError(f"unknown excitation {kind!r} (one of {', '.join(KINDS)})")
    out, t = [], lead_s
    for axis, amp in zip(AXES, AMPLITUDES[output], strict=True):
        shape = (0.6, 0.3, 0.15) if axis == "thrust" else (0.2, 0.12, 0.08)
        if kind == "sweep":
            b = Burst(axis, kind, t, sweep_s, amp, sweep_hz)
        else:
            b = Burst(axis, kind, t, doublets_length(shape, 0.6), amp, shape)
        out.append(b)
        t += b.duration_s + rest_s
    return tuple(out)


def duration_s(bursts: tuple[Burst, ...], rest_s: float = 1.5) -> float:
    """How long a scenario must be to hold ``bursts`` and a rest after the last."""
    return max(b.start_s + b.duration_s for b in bursts) + rest_s


def identification_scenario(bursts: tuple[Burst, ...], height_m: float = 2.0) -> Scenario:
    """A hover at ``height_m`` above the take-off point, as long as ``bursts`` need."""
    return Scenario(name="identify", description="hover with per-axis excitation "
                    "(roll, pitch, yaw, thrust)", duration_s=duration_s(bursts), ts_s=0.004,
                    trajectory=HoverTrajectory("hover", (0.0, 0.0, height_m)))


class IdentificationExcitation:
    """``inner`` (the hover law) with ``bursts`` (default: :func:`schedule` of the output)
    added to its command for ``output``: a name, or a function giving it at each step (the
    offboard chooses its output after the law is made; None: nothing added yet)."""

    def __init__(self, inner: Controller, vehicle: VehicleParams,
                 output: str | Callable[[], str | None],
                 bursts: tuple[Burst, ...] | None = None, segment: int = 1,
                 max_tilt_rad: float = MAX_TILT_RAD) -> None:
        if isinstance(output, str):
            _check_output(output)
        self.inner, self.segment, self.max_tilt_rad = inner, segment, max_tilt_rad
        #: scenario time at which the tilt passed ``max_tilt_rad``: no excitation since
        self.stopped_at: float | None = None
        self._output = output
        self._bursts = bursts
        self.name, self.onboard = inner.name, inner.onboard
        self._inertia = (vehicle.ixx_kg_m2, vehicle.iyy_kg_m2, vehicle.izz_kg_m2)
        self._mass = vehicle.mass_kg
        self._clock = 0
        self._last_t: float | None = None

    def reset(self) -> None:
        self.inner.reset()
        self._clock, self._last_t, self.stopped_at = 0, None, None

    @property
    def output(self) -> str | None:
        out = self._output if isinstance(self._output, str) else self._output()
        return out if out in AMPLITUDES else None

    @property
    def bursts(self) -> tuple[Burst, ...]:
        out = self.output
        if self._bursts is not None:
            return self._bursts
        return () if out is None else schedule(out)

    def excitation(self, t: float) -> tuple[float, float, float, float]:
        """(roll, pitch, yaw, thrust) added at scenario time ``t``, in the output's units."""
        v = [0.0, 0.0, 0.0, 0.0]
        for b in self.bursts:
            v[AXES.index(b.axis)] += b.amplitude * b.value(t)
        return v[0], v[1], v[2], v[3]

    def update(self, t: float, s: VehicleState, r: Reference, dt: float) -> tuple[
            Command, ControlStatus]:
        cmd, st = self.inner.update(t, s, r, dt)
        if self._last_t is not None and t < self._last_t - 1e-9:
            self._clock += 1
        self._last_t = t
        output = self.output
        if self._clock != self.segment or output is None or self.stopped_at is not None:
            return cmd, st
        phi, theta = s.euler_rad[0], s.euler_rad[1]
        if math.acos(max(-1.0, min(1.0, math.cos(phi) * math.cos(theta)))) > self.max_tilt_rad:
            self.stopped_at = t  # as SystemID: out of its envelope, the law alone from here
            return cmd, st
        ex, ey, ez, et = self.excitation(t)
        cmd = cmd._replace(thrust_n=cmd.thrust_n + self._mass * et)
        if output == "actuator":
            jx, jy, jz = self._inertia
            tx, ty, tz = cmd.torque_flu_nm
            cmd = cmd._replace(torque_flu_nm=(tx + jx * ex, ty + jy * ey, tz + jz * ez))
        elif output == "rates":
            p, q, w = st.body_rate_des_flu_rad_s
            st = st._replace(body_rate_des_flu_rad_s=(p + ex, q + ey, w + ez))
        else:
            phi, theta, psi = st.attitude_ref_rad
            st = st._replace(attitude_ref_rad=(phi + ex, theta + ey, psi + ez))
        return cmd, st


def with_amplitude(bursts: tuple[Burst, ...], factor: float) -> tuple[Burst, ...]:
    """``bursts`` with every amplitude times ``factor``."""
    return tuple(replace(b, amplitude=b.amplitude * factor) for b in bursts)


__all__ = ["AMPLITUDES", "AXES", "Burst", "IdentificationExcitation", "duration_s",
           "identification_scenario", "schedule", "with_amplitude"]
