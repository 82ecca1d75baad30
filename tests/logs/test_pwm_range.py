"""The PWM range a motor output is read over: ArduPilot's MOT_PWM_MIN / MOT_PWM_MAX where a
log's parameters give them, 0 meaning "RC3_MIN / RC3_MAX" (ArduPilot's AP_MotorsMulticopter),
else 1000 / 2000 us (the shared ArduCopter log's PARM: MOT_PWM_* 0, RC3 1000 / 2000)."""

from __future__ import annotations

from smc_offboard.autopilots import ardupilot_motors
from smc_offboard.logs.reader import mot_pwm_range


def test_the_logs_parameters_give_the_range() -> None:
    assert mot_pwm_range({"MOT_PWM_MIN": 1100.0, "MOT_PWM_MAX": 1900.0}) == (1100.0, 1900.0)


def test_absent_or_zero_is_rc3s_default_range() -> None:
    assert mot_pwm_range({}) == (1000.0, 2000.0)
    assert mot_pwm_range({"MOT_PWM_MIN": 0.0, "MOT_PWM_MAX": 0.0}) == (1000.0, 2000.0)
    assert mot_pwm_range({"MOT_PWM_MIN": 0.0, "MOT_PWM_MAX": 1950.0}) == (1000.0, 1950.0)


def test_the_personality_outputs_over_the_range_a_log_without_parameters_is_read_over() -> None:
    """The ArduCopter personality's tlog has no PARM: identification reads its SERVO_OUTPUT_RAW
    over the default range, which must be the one it wrote over."""
    assert mot_pwm_range({}) == (ardupilot_motors.PWM_MIN_US, ardupilot_motors.PWM_MAX_US)
