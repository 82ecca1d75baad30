"""ArduCopter's motor outputs as PWM, and back to the mixer's roll / pitch / yaw / collective.

Forward (what ArduCopter writes and SERVO_OUTPUT_RAW reports, ``AP_MotorsMulticopter``):
the mixer's 0..1 thrust demand m_i (``mix_plus``) -> actuator a_i = ``thrust_to_actuator(m_i)``
(MOT_THST_EXPO, MOT_SPIN_MIN/MAX) -> ``output_to_pwm``: PWM_i = MOT_PWM_MIN + (MOT_PWM_MAX -
MOT_PWM_MIN) a_i, truncated to an integer (``int16_t``); disarmed (SpoolState::SHUT_DOWN),
MOT_PWM_MIN (MOT_SAFE_DISARM 0).

Back (:func:`mixer_outputs`, for a log that has the motors and not the rate loop's outputs):
a_i from PWM, m_i = ``actuator_to_thrust(a_i)`` with the same expo (the exact inverse of
``thrust_to_actuator`` on 0..1), then the QUAD/PLUS factors (``PLUS_FACTORS``) inverted:
m_i = c + r f_r,i + p f_p,i + y f_y,i for the four motors is four equations in the collective
c and the FRD torques r, p, y actually applied (after the mixer's yaw cut and scaling).
"""

from __future__ import annotations

import numpy as np

from smc_offboard.autopilots.ardupilot_atc import PLUS_FACTORS, actuator_to_thrust

#: MOT_PWM_MIN / MOT_PWM_MAX of ArduPilot SITL (RC3_MIN / RC3_MAX when MOT_PWM_* are 0, the
#: shared log's PARM: 1000 / 2000 us), what the ArduCopter personality outputs over.
PWM_MIN_US, PWM_MAX_US = 1000, 2000
#: MOT_SPIN_ARM (AP_MOTORS_SPIN_ARM_DEFAULT; the shared log's PARM): armed on the ground.
SPIN_ARM = 0.1


def output_to_pwm(actuator: float, pwm_min: int = PWM_MIN_US, pwm_max: int = PWM_MAX_US) -> int:
    """``AP_MotorsMulticopter::output_to_pwm`` outside SHUT_DOWN: min + (max - min) a, truncated
    toward zero as the float -> int16_t conversion does."""
    return int(pwm_min + (pwm_max - pwm_min) * actuator)


def _plus_inverse() -> np.ndarray:
    """(4, 4): motors' thrust demands (ArduPilot order) -> (roll, pitch, yaw FRD, collective)."""
    a = np.array([[fr, fp, fy, 1.0] for fr, fp, fy in PLUS_FACTORS])
    return np.linalg.inv(a)


_UNMIX = _plus_inverse()


def mixer_outputs(pwm_us: np.ndarray, expo: float, spin_min: float, spin_max: float,
                  pwm_min: float = PWM_MIN_US, pwm_max: float = PWM_MAX_US) -> np.ndarray:
    """(n, 4) PWM of motors 1..4 (QUAD/PLUS, ArduPilot order) -> (n, 4) FLU roll, pitch, yaw
    torques (the vehicle file's unit: AP_MotorsMatrix's factors normalised to 0.5) and the
    collective (mean motor thrust over full thrust). Each PWM is taken at the middle of its
    microsecond (:func:`output_to_pwm` truncates); one at or below ``pwm_min`` (disarmed,
    unused) gives NaN."""
    pwm = np.asarray(pwm_us, float)
    act = (pwm + 0.5 - pwm_min) / (pwm_max - pwm_min)  # the middle of the truncated us
    thrust = np.vectorize(lambda a: actuator_to_thrust(a, expo, spin_min, spin_max))(act)
    thrust = np.where(pwm > pwm_min, thrust, np.nan)
    r, p, y, c = (_UNMIX @ thrust.T)
    return np.column_stack((r, -p, -y, c))

