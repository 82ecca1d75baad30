"""The pre-flight checks' verdicts from what was read and measured (no I/O).

* telemetry rates: the law steps on each new (attitude, local position) pair, and on a new
  attitude alone once 1.5 periods have passed; so ATTITUDE (or ATTITUDE_QUATERNION) must come
  at :data:`ATTITUDE_SHARE` of the control rate at least, LOCAL_POSITION_NED at
  :data:`POSITION_SHARE` (PX4 SIH sends it at half the attitude rate);
* TIMESYNC round trip: p50 and p99 within :data:`ROUND_TRIP_BOUNDS_S` of the output (the lower
  the level commanded, the less delay its loop can take);
* what the autopilot does if this process dies, in words from its parameters;
* the vehicle file against the autopilot: its hover throttle ``m g / T_max`` against
  MPC_THR_HOVER / MOT_THST_HOVER, and the tilt at which its thrust still holds the altitude
  (``acos(hover)``) against the autopilot's tilt limit, refused beyond
  :data:`VEHICLE_REFUSE_FRACTION`;
* a serial link's budget: what the streams and setpoints need each way
  (:mod:`smc_offboard.wire.link_budget`) against what the baud rate carries.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from smc_offboard.core.params import VehicleParams
from smc_offboard.offboard.calibration import Limits
from smc_offboard.wire import flight_modes as fm
from smc_offboard.wire import link_budget as lb

ATTITUDE_SHARE = 0.8
POSITION_SHARE = 0.4
#: Round-trip bounds per output, (p50, p99) in seconds.
ROUND_TRIP_BOUNDS_S = {"actuator": (0.005, 0.015), "rates": (0.010, 0.030),
                       "attitude": (0.020, 0.050), "position": (0.050, 0.150)}
VEHICLE_REFUSE_FRACTION = 0.20

PX4_CHECK_PARAMS = ("COM_OF_LOSS_T", "MPC_THR_HOVER", "MPC_TILTMAX_AIR", "MC_ROLLRATE_MAX",
                    "MC_PITCHRATE_MAX", "MC_YAWRATE_MAX")
ARDUPILOT_CHECK_PARAMS = ("GUID_TIMEOUT", "FS_GCS_ENABLE", "FS_GCS_TIMEOUT", "MOT_THST_HOVER",
                          "ANGLE_MAX", "ATC_ANGLE_MAX", "ATC_RATE_R_MAX", "ATC_RATE_P_MAX",
                          "ATC_RATE_Y_MAX")

#: PX4 <= 1.13 COM_OBL_ACT; 1.14+ COM_OBL_RC_ACT (commander params.c).
PX4_OBL_ACT = {0: "lands", 1: "holds (AUTO.LOITER)", 2: "returns (RTL)", 3: "terminates "
               "(motors off)", 4: "locks down (motors off)"}
PX4_OBL_RC_ACT = {0: "switches to Position mode (with RC; without it lands)",
                  1: "switches to Altitude mode (with RC; without it lands)",
                  2: "switches to Manual (with RC; without it lands)", 3: "returns (RTL)",
                  4: "lands", 5: "holds (AUTO.LOITER)", 6: "terminates (motors off)",
                  7: "disarms"}
#: ArduCopter FS_GCS_ENABLE (Copter Parameters.cpp).
FS_GCS = {1: "RTL", 2: "RTL (continue a mission in AUTO)", 3: "SmartRTL or RTL",
          4: "SmartRTL or land", 5: "land", 6: "DO_LAND_START or RTL", 7: "brake or land"}


@dataclass(frozen=True)
class Verdict:
    """One check's line; ``refused``: the flight must not go on."""

    text: str
    refused: bool = False


def check_params(autopilot: int, px4_minor: int | None) -> tuple[str, ...]:
    """The parameters the checks read (PX4's loss action by release; both when unknown)."""
    if autopilot == fm.MAV_AUTOPILOT_ARDUPILOTMEGA:
        return ARDUPILOT_CHECK_PARAMS
    if autopilot != fm.MAV_AUTOPILOT_PX4:
        return ()
    if px4_minor is None:
        return (*PX4_CHECK_PARAMS, "COM_OBL_ACT", "COM_OBL_RC_ACT")
    return (*PX4_CHECK_PARAMS, "COM_OBL_RC_ACT" if px4_minor >= 14 else "COM_OBL_ACT")


def _fmt(v: float) -> str:
    return f"{v:g}"


def loss_words(autopilot: int, p: Mapping[str, float]) -> Verdict:
    """What the autopilot does when this process dies, from its own parameters."""
    if autopilot == fm.MAV_AUTOPILOT_ARDUPILOTMEGA:
        return _ardupilot_loss(p)
    if autopilot != fm.MAV_AUTOPILOT_PX4:
        return Verdict("if smc-offboard dies: unknown autopilot, nothing known")
    t = p.get("COM_OF_LOSS_T")
    when = ("after COM_OF_LOSS_T (not reported)" if t is None
            else f"COM_OF_LOSS_T = {_fmt(t)} s after the last setpoint")
    if "COM_OBL_RC_ACT" in p:
        v = int(p["COM_OBL_RC_ACT"])
        what = f"{PX4_OBL_RC_ACT.get(v, 'takes an unknown action')} (COM_OBL_RC_ACT = {v})"
    elif "COM_OBL_ACT" in p:
        v = int(p["COM_OBL_ACT"])
        what = f"{PX4_OBL_ACT.get(v, 'takes an unknown action')} (COM_OBL_ACT = {v})"
    else:
        what = "takes its offboard-loss action (COM_OBL_RC_ACT / COM_OBL_ACT not reported)"
    return Verdict(f"if smc-offboard dies: PX4 leaves OFFBOARD {when} and {what}")


def _ardupilot_loss(p: Mapping[str, float]) -> Verdict:
    t = p.get("GUID_TIMEOUT")
    when = "GUID_TIMEOUT (not reported)" if t is None else f"GUID_TIMEOUT = {_fmt(t)} s"
    text = (f"if smc-offboard dies: ArduCopter stays in GUIDED; {when} after the last "
            "attitude target it levels at the last heading and holds the altitude (a "
            "position target: it holds that position)")
    fs = p.get("FS_GCS_ENABLE")
    if fs is None:
        text += "; FS_GCS_ENABLE not reported"
    elif int(fs) == 0:
        text += "; FS_GCS_ENABLE = 0: no GCS failsafe"
    else:
        after = p.get("FS_GCS_TIMEOUT")
        wait = "" if after is None else f" {_fmt(after)} s"
        text += (f"; FS_GCS_ENABLE = {int(fs)}: {FS_GCS.get(int(fs), 'its action')} after"
                 f"{wait} without a GCS heartbeat")
    return Verdict(text)


def vehicle_verdicts(vehicle: VehicleParams, vehicle_file: str,
                     limits: Limits) -> list[Verdict]:
    """The vehicle file's hover throttle and altitude-holding tilt against the autopilot's."""
    own = vehicle.mass_kg * vehicle.gravity_m_s2 / vehicle.max_thrust_n
    out = []
    name = limits.sources.get("hover")
    if limits.hover_throttle is None or name is None:
        out.append(Verdict(f"vehicle file {vehicle_file}: hover throttle m g / T_max = "
                           f"{own:.3f}; the autopilot reports no hover throttle to compare"))
    else:
        off = own / limits.hover_throttle - 1.0
        bad = abs(off) > VEHICLE_REFUSE_FRACTION
        tail = (f" (more than {VEHICLE_REFUSE_FRACTION:.0%} apart: the file does not describe "
                "this vehicle; --vehicle)" if bad else "")
        out.append(Verdict(f"vehicle file {vehicle_file}: hover throttle m g / T_max = "
                           f"{own:.3f} against the autopilot's {name} = "
                           f"{limits.hover_throttle:.3f}: {off:+.0%}{tail}", bad))
    if own < 1.0 and math.isfinite(limits.tilt_max_rad):
        hold = math.acos(own)
        over = limits.tilt_max_rad / hold - 1.0
        bad = over > VEHICLE_REFUSE_FRACTION
        tail = (f" (the autopilot allows {over:.0%} more than the file's thrust holds)"
                if bad else "")
        out.append(Verdict(f"vehicle file {vehicle_file}: holds the altitude up to "
                           f"{math.degrees(hold):.1f} deg of tilt; the autopilot's "
                           f"{limits.sources.get('tilt', 'tilt limit')} = "
                           f"{math.degrees(limits.tilt_max_rad):.1f} deg{tail}", bad))
    rates = [(a, r) for a, r in zip("rpy", limits.rate_max_rad_s, strict=True)
             if math.isfinite(r)]
    if rates:
        listed = ", ".join(f"{limits.sources.get('rate_' + a, a)} = {math.degrees(r):.0f}"
                           for a, r in rates)
        out.append(Verdict(f"rate limits (deg/s): {listed}; the vehicle file sets none, "
                           "the rates and attitude outputs keep the law within them"))
    return out


def raise_advice(autopilot: int, message: str) -> str:
    """How to raise ``message``'s rate on ``autopilot``."""
    if autopilot == fm.MAV_AUTOPILOT_ARDUPILOTMEGA:
        group = "SRx_POSITION" if message == "LOCAL_POSITION_NED" else "SRx_EXTRA1"
        return (f"raise {group} (x: the serial port's MAVLink instance, e.g. SR1_ for "
                "SERIAL1) and check the port's baud rate")
    return (f"raise it with `mavlink stream -d <device> -s {message} -r <Hz>` in the PX4 "
            "shell (or its instance's MAV_x_RATE, the link's byte rate, if that caps it)")


def rate_verdicts(autopilot: int, rate_hz: float, attitude: tuple[str, float],
                  position_hz: float, window: str) -> list[Verdict]:
    """The telemetry rates seen (``attitude``: the faster of ATTITUDE / ATTITUDE_QUATERNION)
    against what a ``rate_hz`` control loop needs."""
    out = []
    for name, seen, share in ((attitude[0], attitude[1], ATTITUDE_SHARE),
                              ("LOCAL_POSITION_NED", position_hz, POSITION_SHARE)):
        need = share * rate_hz
        if seen >= need:
            out.append(Verdict(f"telemetry {name}: {seen:.0f} Hz over {window} (the "
                               f"{rate_hz:g} Hz loop needs >= {need:.0f} Hz)"))
        else:
            out.append(Verdict(f"telemetry {name}: {seen:.0f} Hz over {window}, the "
                               f"{rate_hz:g} Hz loop needs >= {need:.0f} Hz: "
                               f"{raise_advice(autopilot, name)}", True))
    return out


def round_trip_verdict(output: str, p50_p99: tuple[float, float] | None,
                       requests: int) -> Verdict:
    """The TIMESYNC round trip against the output's bounds; unmeasured is said, not refused."""
    lim50, lim99 = ROUND_TRIP_BOUNDS_S[output]
    if p50_p99 is None:
        return Verdict(f"round trip: no TIMESYNC answer to {requests} requests, not measured "
                       f"(the {output} output wants p50 <= {lim50 * 1e3:g} ms, p99 <= "
                       f"{lim99 * 1e3:g} ms)")
    p50, p99 = p50_p99
    bad = p50 > lim50 or p99 > lim99
    tail = ": too slow for this output (a lower-level output needs a faster link; --output)"
    return Verdict(f"round trip (TIMESYNC): p50 {p50 * 1e3:.2f} ms, p99 {p99 * 1e3:.2f} ms; "
                   f"the {output} output takes p50 <= {lim50 * 1e3:g} ms, p99 <= "
                   f"{lim99 * 1e3:g} ms{tail if bad else ''}", bad)


def link_budget_verdict(address: str, baud: int, rate_hz: float, output: str,
                        signed: bool) -> Verdict:
    """A serial link at ``baud`` against what a ``rate_hz`` flight with ``output``'s setpoints
    needs each way (signed or not)."""
    need = lb.link_need(output, signed)
    gives = lb.link_bytes_per_s(baud)
    usable = lb.USABLE_SHARE * gives
    up, down = need.up.at(rate_hz), need.down.at(rate_hz)
    signing = ", signed" if signed else ""
    text = (f"link budget: {address} at {baud} baud carries {gives:.0f} B/s each way "
            f"(the flight plans on {lb.USABLE_SHARE:.0%}: {usable:.0f} B/s); the {rate_hz:g} "
            f"Hz loop needs {up:.0f} B/s up ({lb.SETPOINT_MESSAGES[output]}{signing}) and "
            f"{down:.0f} B/s down ({' + '.join(lb.CONTROL_RATE_STREAMS)})")
    if need.fits(rate_hz, baud):
        return Verdict(text)
    fit = lb.fitting_rate(need, baud)
    advice = (f"--rate {fit} or lower fits" if fit > 0
              else "no control rate fits: a faster link (baud rate)")
    return Verdict(f"{text}: does not fit, {advice}", True)


__all__ = ["ATTITUDE_SHARE", "POSITION_SHARE", "ROUND_TRIP_BOUNDS_S", "VEHICLE_REFUSE_FRACTION",
           "Verdict", "check_params", "link_budget_verdict", "loss_words", "rate_verdicts",
           "raise_advice", "round_trip_verdict", "vehicle_verdicts"]
