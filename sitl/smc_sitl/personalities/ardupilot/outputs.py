"""What ArduCopter's SERVO_OUTPUT_RAW carries: its motor outputs, not the plant's rotor speeds.

ArduCopter (``GCS_MAVLINK::send_servo_output_raw``) reports the PWM each output channel was
last written, which for motors 1..4 is ``AP_MotorsMulticopter::output_to_pwm`` of the motor's
``_actuator`` (:func:`smc_offboard.autopilots.ardupilot_motors.output_to_pwm`): the attitude
controller's mixer through the thrust curve (MOT_THST_EXPO, MOT_SPIN_MIN / MAX), at MOT_PWM_MIN
.. MAX. The snapshots here carry that actuator (:meth:`ArduCopterFlight.motor_outputs`) as the
telemetry's motor outputs, which the shared SERVO_OUTPUT_RAW encoder writes as PWM.
"""

from __future__ import annotations

from typing import cast

from smc_offboard.model.dynamics import State
from smc_sitl.personalities.ardupilot.flight import ArduCopterFlight
from smc_sitl.snapshots import Snapshots
from smc_sitl.telemetry import Telemetry


class ArduSnapshots(Snapshots):
    """The shared snapshots with ArduCopter's motor outputs (motors 1..4, ArduPilot's order)."""

    def _snapshot(self, t_us: int, x: State, truth: bool = False) -> Telemetry:
        tel = super()._snapshot(t_us, x, truth)
        tel.motor_outputs = cast(ArduCopterFlight, self.vehicle.flight).motor_outputs()
        return tel
