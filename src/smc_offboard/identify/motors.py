"""ArduCopter's applied torques and collective from its motor outputs, for a log with the motors
(SERVO_OUTPUT_RAW, RCOU) and neither ACTUATOR_CONTROL_TARGET nor the rate loop's outputs: a
tlog of an ArduCopter flight (ArduPilot streams no ACTUATOR_CONTROL_TARGET).

PWM -> actuator -> thrust fraction -> roll / pitch / yaw / collective by the project's model of
ArduCopter's output chain (:func:`smc_offboard.autopilots.ardupilot_motors.mixer_outputs`: the
inverse of ``output_to_pwm``, ``thrust_to_actuator`` and the QUAD/PLUS mixer). The chain's
parameters come from the log when it has them (a DataFlash PARM), else ArduPilot's defaults as
``params/gains/ardupilot_atc.yaml`` records them (MOT_THST_EXPO, MOT_SPIN_MIN / MAX) and ArduPilot
SITL's PWM range (MOT_PWM_MIN / MAX 1000 / 2000 us).
"""

from __future__ import annotations

import numpy as np

from smc_offboard.autopilots.ardupilot_motors import mixer_outputs
from smc_offboard.core.params import PARAMS_DIR, ArduCopterATCGains, load
from smc_offboard.logs import segments
from smc_offboard.logs.reader import RawLog, Series, mot_pwm_range
from smc_offboard.wire.flight_modes import MAV_AUTOPILOT_ARDUPILOTMEGA

#: FRAME_CLASS 1 (quad), FRAME_TYPE 0 (plus): the mixer the inversion knows.
QUAD_PLUS = (1.0, 0.0)
N_MOTORS = 4


def _chain(params: dict[str, float]) -> tuple[tuple[float, float, float, float, float], str]:
    """(MOT_THST_EXPO, MOT_SPIN_MIN, MOT_SPIN_MAX, PWM min, PWM max), and where they came from."""
    g = load(PARAMS_DIR / "gains" / "ardupilot_atc.yaml", ArduCopterATCGains)
    names = ("MOT_THST_EXPO", "MOT_SPIN_MIN", "MOT_SPIN_MAX", "MOT_PWM_MIN", "MOT_PWM_MAX")
    have = [n for n in names if n in params]
    pwm_min, pwm_max = mot_pwm_range(params)
    vals = (params.get("MOT_THST_EXPO", g.mot_thst_expo),
            params.get("MOT_SPIN_MIN", g.mot_spin_min),
            params.get("MOT_SPIN_MAX", g.mot_spin_max), pwm_min, pwm_max)
    text = (f"MOT_THST_EXPO {vals[0]:g}, MOT_SPIN_MIN {vals[1]:g}, MOT_SPIN_MAX {vals[2]:g}, "
            f"PWM {pwm_min:g}..{pwm_max:g} us")
    how = ("from the log" if len(have) == len(names) else
           "ArduPilot's defaults (params/gains/ardupilot_atc.yaml; PWM: ArduPilot SITL's), "
           "the log has " + (", ".join(have) if have else "none of them"))
    return vals, f"{text}, {how}"


def motor_commands(raw: RawLog) -> tuple[Series | None, str]:
    """(roll, pitch, yaw FLU, throttle = collective) from an ArduCopter QUAD/PLUS's motors 1..4
    and what they were derived from; (None, why not) for another vehicle or frame, or no
    motors in the log."""
    v = segments.find_vehicle(raw.heartbeats)
    if v is None or v.autopilot != MAV_AUTOPILOT_ARDUPILOTMEGA:
        return None, "none"
    frame = (raw.params.get("FRAME_CLASS", QUAD_PLUS[0]), raw.params.get("FRAME_TYPE",
                                                                          QUAD_PLUS[1]))
    s = raw.series.get("servo_output")
    if s is None or len(s) < 8 or frame != QUAD_PLUS:
        return None, "none"
    if raw.format == "tlog":
        own = s.from_source(v.sysid, v.compid)
        s = own if len(own) >= 8 else s
    cols = [f"servo{i}_us" for i in range(1, N_MOTORS + 1)]
    if not all(c in s.cols for c in cols):
        return None, "none"
    (expo, lo_s, hi_s, lo, hi), chain = _chain(raw.params)
    out = mixer_outputs(np.column_stack([s.cols[c] for c in cols]), expo, lo_s, hi_s, lo, hi)
    if np.count_nonzero(np.all(np.isfinite(out), axis=1)) < 8:
        return None, "none"
    name = raw.names.get("servo_output", "SERVO_OUTPUT_RAW")
    series = Series(s.t, s.src, s.boot_s, {"roll": out[:, 0], "pitch": out[:, 1],
                                           "yaw": out[:, 2], "throttle": out[:, 3]})
    assumed = "" if "FRAME_CLASS" in raw.params else " assumed (not in the log)"
    return series, (f"{name} motors 1-{N_MOTORS} through ArduCopter's thrust curve and QUAD/PLUS"
                    f"{assumed} mixer inverted ({chain})")
