"""ArduCopter's attitude controller, rate loop and motor mixer, as the ArduPilot personality runs.

One :meth:`ArduCopterATC.update` is one ArduCopter fast loop (400 Hz, SCHED_LOOP_RATE), in the
order of ``Copter::fast_loop``: the rate PIDs run first on the latest (filtered) gyro and the rate
target of the previous loop (``AC_AttitudeControl_Multi::rate_controller_run``), the motors mix
and output (``AP_MotorsMatrix::output_armed_stabilizing``, ``AP_MotorsMulticopter::
output_to_motors``), then the flight mode's attitude input and throttle update the targets for
the next loop (``ModeGuided::angle_control_run``). Sources, ArduPilot master (libraries/):

* ``AC_AttitudeControl/AC_AttitudeControl.cpp``: ``input_rate_bf_roll_pitch_yaw_rads``,
  ``input_quaternion``, ``update_attitude_target``, ``attitude_controller_run_quat``,
  ``thrust_heading_rotation_angles``, ``thrust_vector_rotation_angles``,
  ``input_shaping_angle``, ``input_shaping_ang_vel``, ``ang_vel_limit``,
  ``update_ang_vel_target_from_att_error`` and the limits of ``AC_AttitudeControl.h``;
* ``AC_AttitudeControl/AC_AttitudeControl_Multi.cpp``: ``rate_controller_run``,
  ``set_throttle_out``, ``get_throttle_boosted``, ``get_throttle_avg_max``;
* ``AC_PID/AC_PID.cpp``: ``update_all``, ``update_i``; ``AP_Math/control.cpp``:
  ``sqrt_controller``, ``inv_sqrt_controller``; ``Filter/LowPassFilter2p`` (INS_GYRO_FILTER);
* ``AP_Motors/AP_MotorsMatrix.cpp``: QUAD/PLUS factors, ``normalise_rpy_factors``,
  ``output_armed_stabilizing``; ``AP_Motors/AP_MotorsMulticopter.cpp``: ``thrust_to_actuator``
  and ``apply_thrust_curve_and_volt_scaling`` (MOT_THST_EXPO, MOT_SPIN_MIN/MAX);
* ``SITL/SIM_Motor.cpp``: ``pwm_to_command``, ``calc_thrust`` (how the rotor turns the
  actuator value into thrust).

Not modelled: battery-voltage and air-density compensation (``get_compensation_gain`` = 1, the
plant has no sag). The shared log's ArduCopter had it on (MOT_BAT_VOLT_MAX 12.8, MOTB.LiftMax
0.97-1.0, BAT.Volt 12.6 throughout); applied simply (1/LiftMax, 1/air-density ratio 0.945 on
the mixer input, the battery ratio on the curve) it changes the unsaturated steps' output match
by 0.001 rms and breaks the steps with motors at MOT_SPIN_MAX (pitch 52.79 s never rises), so
how it meets the limits would have to be modelled too. Nor: thrust boost on motor loss,
SMAX/PDMX/notch filters (0 in the log), the landed gain reduction and the landed I-term relax
(``make_safe_ground_handling``), the throttle low-pass (PILOT_THR_FILT 0 = off). The
throttle/attitude mix is ATC_THR_MIX_MAX, what ``Copter::update_throttle_mix`` sets in flight
in GUIDED.

Replaying a DataFlash log (:meth:`ArduCopterATC.update` with ``gyro_filtered``,
:meth:`ArduCopterATC.set_attitude_target`, :meth:`ArduCopterATC.set_rate_target`,
:meth:`ArduCopterATC.match_rate_outputs`, :meth:`ArduCopterATC.prime_gyro_filter`): RATE.R is
already INS_GYRO_FILTER's output (``AP_AHRS::get_gyro_latest``, what ``rate_controller_run``
uses), so it must not be filtered again: a second 20 Hz Butterworth delays it by its group
delay sqrt(2) / (2 pi 20 Hz) = 11 ms, and held on the shared log the roll output RATE.ROut is
then missed by 0.24 rms instead of 0.011.

Frames: the interface is ENU/FLU (:mod:`smc_offboard.core.frames`); inside, NED/FRD as ArduPilot.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from smc_offboard.autopilots.ardupilot_target import thrust_heading_rotation
from smc_offboard.core.frames import (
    Quat,
    flu_to_frd,
    frd_to_flu,
    quat_conj,
    quat_enu_to_ned,
    quat_from_euler,
    quat_from_rotation_vector,
    quat_mul,
    quat_normalise,
    quat_rotate,
    rotation_vector,
    wrap_pi,
)
from smc_offboard.core.params import ArduCopterATCGains, ArduPilotRatePID, VehicleParams
from smc_offboard.core.types import Command, Vec3, VehicleState
from smc_offboard.model import allocation

#: AC_AttitudeControl.h limits on the angle controller's sqrt-controller acceleration (rad/s^2).
ACCEL_RP_CONTROLLER_MIN = math.radians(40.0)
ACCEL_RP_CONTROLLER_MAX = math.radians(720.0)
ACCEL_Y_CONTROLLER_MIN = math.radians(10.0)
ACCEL_Y_CONTROLLER_MAX = math.radians(120.0)
#: Thrust-vector error above which yaw is blended out / held (AC_ATTITUDE_THRUST_ERROR_ANGLE_RAD).
THRUST_ERROR_ANGLE = math.radians(30.0)
#: AC_ATTITUDE_YAW_MAX_ERROR_ANGLE_RAD.
YAW_MAX_ERROR_ANGLE = math.radians(45.0)
#: AP_MotorsMatrix QUAD/PLUS after normalise_rpy_factors: (roll, pitch, yaw) per motor 1..4 at
#: 90 (right, CCW), -90 (left, CCW), 0 (front, CW), 180 deg (back, CW).
PLUS_FACTORS = ((-0.5, 0.0, 0.5), (0.5, 0.0, 0.5), (0.0, 0.5, -0.5), (0.0, -0.5, -0.5))
#: Our rotor i (allocation: left, front, right, back) is ArduPilot's motor PLUS_ORDER[i].
PLUS_ORDER = (1, 2, 0, 3)

_UP: Vec3 = (0.0, 0.0, -1.0)  # thrust direction in any FRD frame


# ------------------------------------------------------------------------------ pure pieces
def sqrt_controller(error: float, p: float, second_ord_lim: float, dt: float) -> float:
    """AP_Math ``sqrt_controller``: P near zero, sqrt(2 a |e|) beyond a / p^2, never past e/dt."""
    if second_ord_lim <= 0.0:
        rate = error * p
    elif p == 0.0:
        rate = math.copysign(math.sqrt(2.0 * second_ord_lim * abs(error)), error) if error else 0.0
    else:
        linear_dist = second_ord_lim / (p * p)
        if error > linear_dist:
            rate = math.sqrt(2.0 * second_ord_lim * (error - 0.5 * linear_dist))
        elif error < -linear_dist:
            rate = -math.sqrt(2.0 * second_ord_lim * (-error - 0.5 * linear_dist))
        else:
            rate = error * p
    if dt > 0.0:
        lim = abs(error) / dt
        return min(max(rate, -lim), lim)
    return rate


def inv_sqrt_controller(output: float, p: float, d_max: float) -> float:
    """AP_Math ``inv_sqrt_controller``: the error for which :func:`sqrt_controller` gives
    ``output``."""
    if d_max > 0.0 and p == 0.0:
        return output * output / (2.0 * d_max)
    if d_max <= 0.0:
        return output / p if p != 0.0 else 0.0
    if abs(output) < d_max / p:
        return output / p
    stopping = 0.5 * d_max / (p * p) + output * output / (2.0 * d_max)
    return stopping if output > 0.0 else -stopping


def input_shaping_ang_vel(target: float, desired: float, accel_max: float, dt: float,
                          input_tc: float) -> float:
    """``AC_AttitudeControl::input_shaping_ang_vel``: slew ``target`` toward ``desired`` through a
    sqrt controller of gain 1/tc (tc > 0), by at most ``accel_max dt`` per step (accel_max > 0)."""
    if input_tc > 0.0:
        desired = target + sqrt_controller(desired - target, 1.0 / max(input_tc, 0.01), 0.0,
                                           dt) * dt
    if accel_max > 0.0:
        step = accel_max * dt
        return min(max(desired, target - step), target + step)
    return desired


def input_shaping_angle(error: float, input_tc: float, accel_max: float, target: float,
                        desired: float, max_ang_vel: float, dt: float) -> float:
    """``AC_AttitudeControl::input_shaping_angle``: the rate that stops at the angle ``error`` with
    deceleration ``accel_max`` (sqrt controller, gain 1/tc) plus ``desired``, held to
    ``max_ang_vel`` (> 0) and slewed by at most ``accel_max dt``."""
    desired += sqrt_controller(error, 1.0 / max(input_tc, 0.01), accel_max, dt)
    if max_ang_vel > 0.0:
        desired = min(max(desired, -max_ang_vel), max_ang_vel)
    return input_shaping_ang_vel(target, desired, accel_max, dt, 0.0)


def ang_vel_limit(w: Vec3, roll_max: float, pitch_max: float, yaw_max: float) -> Vec3:
    """``AC_AttitudeControl::ang_vel_limit`` (rad/s; a zero limit is off): roll and pitch scaled
    together on the ellipse of their limits, yaw clipped."""
    x, y, z = w
    if roll_max == 0.0 or pitch_max == 0.0:
        if roll_max != 0.0:
            x = min(max(x, -roll_max), roll_max)
        if pitch_max != 0.0:
            y = min(max(y, -pitch_max), pitch_max)
    else:
        n = math.hypot(x / roll_max, y / pitch_max)
        if n > 1.0:
            x, y = x / n, y / n
    if yaw_max != 0.0:
        z = min(max(z, -yaw_max), yaw_max)
    return (x, y, z)


def thrust_to_actuator(thrust: float, expo: float, spin_min: float, spin_max: float) -> float:
    """``AP_MotorsMulticopter::thrust_to_actuator`` with lift_max = battery scale = 1: the 0..1
    thrust demand through the inverse of (1-e) c + e c^2 (MOT_THST_EXPO), into SPIN_MIN..MAX."""
    t = min(max(thrust, 0.0), 1.0)
    e = min(max(expo, -1.0), 1.0)
    if e == 0.0:
        c = t
    else:
        c = ((e - 1.0) + math.sqrt((1.0 - e) ** 2 + 4.0 * e * t)) / (2.0 * e)
    return spin_min + (spin_max - spin_min) * min(max(c, 0.0), 1.0)


def actuator_to_thrust(actuator: float, expo: float, spin_min: float, spin_max: float) -> float:
    """SIM_Motor ``pwm_to_command`` + ``calc_thrust`` (no inflow), as a fraction of full thrust:
    c = (a - SPIN_MIN) / (SPIN_MAX - SPIN_MIN) in 0..1, thrust = (1-e) c + e c^2 (prop expo e)."""
    c = min(max((actuator - spin_min) / (spin_max - spin_min), 0.0), 1.0)
    return (1.0 - expo) * c + expo * c * c


def throttle_boosted(throttle: float, cos_tilt: float, thrust_angle_rad: float) -> float:
    """``AC_AttitudeControl_Multi::get_throttle_boosted``: throttle / cos(lean), the cosine held to
    >= 0.1, faded to zero between ~84 and 90 deg of tilt (inverted factor clamp(10 cos, 0, 1))."""
    inverted = min(max(10.0 * cos_tilt, 0.0), 1.0)
    return throttle * inverted / min(max(math.cos(thrust_angle_rad), 0.1), 1.0)


def _alpha(dt: float, cutoff_hz: float) -> float:
    """AP_Math ``calc_lowpass_alpha_dt``; a cutoff <= 0 passes the input."""
    if cutoff_hz <= 0.0 or dt <= 0.0:
        return 1.0
    return dt / (dt + 1.0 / (2.0 * math.pi * cutoff_hz))


# ------------------------------------------------------------------------------ filters
class _RatePID:
    """``AC_PID::update_all`` + ``update_i`` (no SMAX, PDMX, notches, D_FF), ``get_ff``."""

    def __init__(self, g: ArduPilotRatePID) -> None:
        self.g = g
        self.reset()

    def reset(self) -> None:
        self.target = self.error = self.derivative = self.integrator = 0.0
        self._fresh = True

    def update(self, target: float, measurement: float, dt: float, limit: bool) -> float:
        g = self.g
        if self._fresh:
            self._fresh = False
            self.target, self.error, self.derivative = target, target - measurement, 0.0
        else:
            error_last = self.error
            self.target += _alpha(dt, g.fltt_hz) * (target - self.target)
            self.error += _alpha(dt, g.flte_hz) * ((self.target - measurement) - self.error)
            if dt > 0.0:
                self.derivative += _alpha(dt, g.fltd_hz) * (
                    (self.error - error_last) / dt - self.derivative)
        if g.i != 0.0 and dt > 0.0:
            if not limit or self.integrator * self.error < 0.0:
                self.integrator = min(max(self.integrator + self.error * g.i * dt, -g.imax),
                                      g.imax)
        else:
            self.integrator = 0.0
        return self.error * g.p + self.derivative * g.d + self.integrator

    @property
    def ff(self) -> float:
        return self.target * self.g.ff


class LowPass2p:
    """``LowPassFilter2p`` (``DigitalBiquadFilter``): 2nd-order Butterworth on a 3-vector,
    started at the first sample (its ``reset(sample)``)."""

    def __init__(self, cutoff_hz: float) -> None:
        self.cutoff_hz = cutoff_hz
        self._dt = -1.0
        self._c = (1.0, 0.0, 0.0, 0.0, 0.0)
        self._d: list[list[float]] | None = None

    def reset(self) -> None:
        self._d = None

    def apply(self, v: Vec3, dt: float) -> Vec3:
        if self.cutoff_hz <= 0.0 or dt <= 0.0 or self.cutoff_hz >= 0.5 / dt:
            return v
        if dt != self._dt:
            ohm = math.tan(math.pi * self.cutoff_hz * dt)
            k = 2.0 * math.cos(math.pi / 4.0) * ohm
            c = 1.0 + k + ohm * ohm
            b0 = ohm * ohm / c
            self._c = (b0, 2.0 * b0, b0, 2.0 * (ohm * ohm - 1.0) / c, (1.0 - k + ohm * ohm) / c)
            self._dt = dt
        b0, b1, b2, a1, a2 = self._c
        if self._d is None:
            self._d = [[x / (b0 + b1 + b2)] * 2 for x in v]
        out = []
        for x, d in zip(v, self._d, strict=True):
            d0 = x - d[0] * a1 - d[1] * a2
            out.append(d0 * b0 + d[0] * b1 + d[1] * b2)
            d[1], d[0] = d[0], d0
        return (out[0], out[1], out[2])


@dataclass(frozen=True, slots=True)
class MixerLimits:
    """``AP_Motors::limit`` flags after a mix (the rate PIDs' I anti-windup of the next loop)."""

    roll: bool = False
    pitch: bool = False
    yaw: bool = False
    throttle_lower: bool = False
    throttle_upper: bool = False


def mix_plus(roll: float, pitch: float, yaw: float, throttle: float, throttle_avg_max: float,
             yaw_headroom: float) -> tuple[tuple[float, float, float, float], MixerLimits]:
    """``AP_MotorsMatrix::output_armed_stabilizing`` for QUAD/PLUS (no thrust boost,
    compensation gain 1, throttle_thrust_max 1): the four motors' 0..1 thrust demands
    (ArduPilot motor order) and the limit flags."""
    thr_lower = thr_upper = lim_yaw = lim_rp = False
    if throttle <= 0.0:
        throttle, thr_lower = 0.0, True
    if throttle >= 1.0:
        throttle, thr_upper = 1.0, True
    avg_max = min(max(throttle_avg_max, throttle), 1.0)
    best_rpy = min(0.5, avg_max)
    rp = [roll * fr + pitch * fp for fr, fp, _ in PLUS_FACTORS]
    yaw_allowed = 1.0
    for out, (_, _, fy) in zip(rp, PLUS_FACTORS, strict=True):
        if yaw * fy > 0.0:
            yaw_allowed = min(yaw_allowed, abs(max(1.0 - (best_rpy + out), 0.0) / fy))
        else:
            yaw_allowed = min(yaw_allowed, abs(max(best_rpy + out, 0.0) / fy))
    yaw_allowed = max(yaw_allowed, yaw_headroom * 0.001)
    if abs(yaw) > yaw_allowed:
        yaw, lim_yaw = min(max(yaw, -yaw_allowed), yaw_allowed), True
    rpy = [out + yaw * fy for out, (_, _, fy) in zip(rp, PLUS_FACTORS, strict=True)]
    low, high = min(min(rpy), 1.0), max(max(rpy), -1.0)
    scale = 1.0
    if high - low > 1.0:
        scale = 1.0 / (high - low)
    if avg_max + low < 0.0:
        scale = min(scale, -avg_max / low)
    high, low = high * scale, low * scale
    best_rpy = -low
    thr_adj = throttle - best_rpy
    if scale < 1.0:
        lim_rp = lim_yaw = True
        thr_upper = thr_upper or thr_adj > 0.0
        thr_adj = 0.0
    elif thr_adj < 0.0:
        thr_adj = 0.0
    elif thr_adj > 1.0 - (best_rpy + high):
        thr_adj, thr_upper = 1.0 - (best_rpy + high), True
    base = best_rpy + thr_adj
    m1, m2, m3, m4 = (base + scale * v for v in rpy)
    return (m1, m2, m3, m4), MixerLimits(lim_rp, lim_rp, lim_yaw, thr_lower, thr_upper)


# ------------------------------------------------------------------------------ controller
class ArduCopterATC:
    """ArduCopter's attitude + rate controller and QUAD/PLUS mixer behind SET_ATTITUDE_TARGET.

    :meth:`update` takes the vehicle state, the GUIDED attitude target (ENU/FLU quaternion, or
    None for rates only), the body-rate target / feed-forward (FLU rad/s, or None = zero) and
    the 0..1 thrust ArduCopter hands ``set_throttle_out``; it returns the collective thrust and
    FLU torques whose allocation on ``vehicle`` gives each rotor the thrust ArduCopter's mixer
    and thrust curve give it (rotor full scale ``b Omega_max^2``).
    """

    def __init__(self, gains: ArduCopterATCGains, vehicle: VehicleParams) -> None:
        self.gains = gains
        self.vehicle = vehicle
        self._pids = (_RatePID(gains.rat_rll), _RatePID(gains.rat_pit), _RatePID(gains.rat_yaw))
        self._gyro_filter = LowPass2p(gains.ins_gyro_filter_hz)
        self.reset()

    # -- limits in SI
    @property
    def accel_max_rad_s2(self) -> Vec3:
        g = self.gains
        return (math.radians(g.accel_r_max_cdss * 0.01), math.radians(g.accel_p_max_cdss * 0.01),
                math.radians(g.accel_y_max_cdss * 0.01))

    @property
    def rate_max_rad_s(self) -> Vec3:
        g = self.gains
        return (math.radians(g.rate_r_max_degs), math.radians(g.rate_p_max_degs),
                math.radians(g.rate_y_max_degs))

    def reset(self) -> None:
        """Forget every state; the next :meth:`update` starts from the vehicle's attitude and
        rates (``relax_attitude_controllers``: no error, integrators zero)."""
        for pid in self._pids:
            pid.reset()
        self._gyro_filter.reset()
        self._fresh = True
        self._att_target: Quat = (1.0, 0.0, 0.0, 0.0)
        self._desired: Quat | None = None
        self._last_attitude_in: Quat | None = None
        self._ang_vel_target: Vec3 = (0.0, 0.0, 0.0)
        self._rate_target: Vec3 = (0.0, 0.0, 0.0)
        self._gyro: Vec3 = (0.0, 0.0, 0.0)
        self._thrust_angle = 0.0
        self._thrust_error_angle = 0.0
        self._ff_scalar = 1.0
        self._throttle = 0.0
        self._throttle_avg_max = 0.0
        self.limits = MixerLimits()
        self.rate_out: Vec3 = (0.0, 0.0, 0.0)
        self.motor_thrust: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
        self.actuator: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    # -- what the DataFlash log calls RATE.RDes / RATE.R / RATE.ROut..YOut (FLU here)
    @property
    def rate_target_flu(self) -> Vec3:
        """The rate PIDs' target (RATE.RDes/PDes/YDes), rad/s."""
        return frd_to_flu(self._rate_target)

    @property
    def shaped_rate_flu(self) -> Vec3:
        """The shaped body-rate feed-forward ``_ang_vel_target`` (before the angle P), rad/s."""
        return frd_to_flu(self._ang_vel_target)

    @property
    def gyro_flu(self) -> Vec3:
        """The INS_GYRO_FILTER-filtered rates the rate loop uses (RATE.R/P/Y), rad/s."""
        return frd_to_flu(self._gyro)

    @property
    def throttle_out(self) -> float:
        """The boosted 0..1 throttle the mixer gets (RATE.AOut)."""
        return self._throttle

    def set_attitude_target(self, attitude_flu: Quat) -> None:
        """Put the attitude target (``_attitude_target``, logged as ANG/ATT DesRoll...) at
        ``attitude_flu``, rates and integrators kept, as ``inertial_frame_reset`` moves it; a
        replayed DataFlash log holds the controller on the autopilot's own target with this."""
        self._att_target = quat_enu_to_ned(quat_normalise(attitude_flu))

    def set_rate_target(self, rates_flu: Vec3) -> None:
        """Put the rate PIDs' target for the next loop (``_ang_vel_body``, RATE.RDes/PDes/YDes)
        at ``rates_flu`` (FLU rad/s): a replay holds the rate loop on the autopilot's own
        target with this, after :meth:`update` has computed the model's."""
        self._rate_target = flu_to_frd(rates_flu)

    def prime_gyro_filter(self, rates_flu: Sequence[Vec3], dt_s: float) -> None:
        """Run INS_GYRO_FILTER from rest over the body rates ``rates_flu`` (FLU rad/s, one per
        ``dt_s``) and nothing else: the filter's state when a replay hands the loop over to a
        plant whose true rates these were (:attr:`gyro_flu` is its last output)."""
        self._gyro_filter.reset()
        for w in rates_flu:
            self._gyro = self._gyro_filter.apply(flu_to_frd(w), dt_s)

    def match_rate_outputs(self, outputs: Vec3) -> None:
        """Move each rate PID's integrator (within +-IMAX) so that the last loop's output
        :attr:`rate_out` (P + I + D + FF) becomes ``outputs``, ArduPilot's roll / pitch / yaw
        (RATE.ROut/POut/YOut): a replayed DataFlash log, which has no PIDR/PIDP/PIDY at
        LOG_BITMASK 176127, holds the rate loops on the autopilot's own integrators with this."""
        for pid, want, have in zip(self._pids, outputs, self.rate_out, strict=True):
            imax = pid.g.imax
            pid.integrator = min(max(pid.integrator + want - have, -imax), imax)

    def update(self, s: VehicleState, dt_s: float, *, attitude_flu: Quat | None,
               rates_flu: Vec3 | None, throttle: float, gyro_filtered: bool = False) -> Command:
        """One fast loop; raises ValueError for a non-finite input or dt <= 0.

        ``gyro_filtered``: the state's body rates are already INS_GYRO_FILTER's output (RATE.R of
        a replayed log) and are used as they are; the filter restarts on them, so that a loop
        without the flag continues from there (``LowPassFilter2p::reset(sample)``)."""
        vals = [dt_s, throttle, *(attitude_flu or ()), *(rates_flu or ())]
        if not all(math.isfinite(v) for v in vals) or dt_s <= 0.0:
            raise ValueError(f"ArduCopterATC.update: bad input dt={dt_s} attitude={attitude_flu} "
                             f"rates={rates_flu} throttle={throttle}")
        att_body = quat_enu_to_ned(quat_from_euler(s.euler_rad))
        if gyro_filtered:
            self._gyro_filter.reset()
            self._gyro = flu_to_frd(s.rates_flu_rad_s)
        else:
            self._gyro = self._gyro_filter.apply(flu_to_frd(s.rates_flu_rad_s), dt_s)
        if self._fresh:
            self._relax(att_body)
            self._set_throttle_out(throttle, att_body)
        cmd = self._rate_controller_and_motors(dt_s)
        if attitude_flu is None:
            self._desired = self._last_attitude_in = None
            self._input_rate_bf(rates_flu or (0.0, 0.0, 0.0), dt_s)
        else:
            self._input_quaternion(attitude_flu, rates_flu or (0.0, 0.0, 0.0), dt_s)
        self._attitude_controller_run_quat(att_body, dt_s)
        self._set_throttle_out(throttle, att_body)
        return cmd

    # -- AC_AttitudeControl
    def _relax(self, att_body: Quat) -> None:
        self._fresh = False
        self._att_target = att_body
        self._ang_vel_target = self._rate_target = self._gyro
        for pid in self._pids:
            pid.reset()

    def _update_attitude_target(self, dt: float) -> None:
        w = self._ang_vel_target
        self._att_target = quat_normalise(quat_mul(
            self._att_target, quat_from_rotation_vector((w[0] * dt, w[1] * dt, w[2] * dt))))

    def _input_rate_bf(self, rates_flu: Vec3, dt: float) -> None:
        """``input_rate_bf_roll_pitch_yaw_rads``: each body rate slewed by ATC_ACCEL_*_MAX with
        the rate time constants ACRO_RP_RATE_TC / PILOT_Y_RATE_TC (no ATC_RATE_*_MAX here)."""
        self._update_attitude_target(dt)
        g = self.gains
        want = flu_to_frd(rates_flu)
        if g.rate_ff_enab:
            tcs = (g.acro_rp_rate_tc_s, g.acro_rp_rate_tc_s, g.pilot_y_rate_tc_s)
            self._ang_vel_target = tuple(  # type: ignore[assignment]
                input_shaping_ang_vel(t, d, a, dt, tc) for t, d, a, tc in
                zip(self._ang_vel_target, want, self.accel_max_rad_s2, tcs, strict=True))
        else:
            self._att_target = quat_normalise(quat_mul(self._att_target, quat_from_rotation_vector(
                (want[0] * dt, want[1] * dt, want[2] * dt))))
            self._ang_vel_target = (0.0, 0.0, 0.0)

    def _input_quaternion(self, attitude_flu: Quat, rates_flu: Vec3, dt: float) -> None:
        """``input_quaternion(attitude_desired_quat, ang_vel_body)``: the desired attitude (held
        and advanced by its body rates between new targets, as ArduCopter's guided state is)
        shaped by ATC_INPUT_TC, ATC_ACCEL_*_MAX and ATC_RATE_*_MAX."""
        if attitude_flu != self._last_attitude_in or self._desired is None:
            self._last_attitude_in = attitude_flu
            self._desired = quat_enu_to_ned(quat_normalise(attitude_flu))
        self._update_attitude_target(dt)
        g = self.gains
        rmax = self.rate_max_rad_s
        w_body = ang_vel_limit(flu_to_frd(rates_flu), *rmax)
        desired = self._desired
        w = quat_rotate(desired, w_body)
        if g.rate_ff_enab:
            err = rotation_vector(quat_mul(quat_conj(self._att_target), desired))
            self._ang_vel_target = tuple(  # type: ignore[assignment]
                input_shaping_angle(wrap_pi(e), g.input_tc_s, a, t, d, m, dt) for e, a, t, d, m in
                zip(err, self.accel_max_rad_s2, self._ang_vel_target, w, rmax, strict=True))
        else:
            self._att_target = desired
            self._ang_vel_target = w
        self._desired = quat_normalise(quat_mul(desired, quat_from_rotation_vector(
            (w[0] * dt, w[1] * dt, w[2] * dt))))

    def _thrust_heading_rotation_angles(self, att_body: Quat) -> Vec3:
        """``thrust_heading_rotation_angles``: thrust-vector correction (x, y) then heading (z),
        the heading error held to what saturates the yaw output at zero rate."""
        body_vec = quat_rotate(att_body, _UP)
        self._thrust_angle = math.acos(min(max(-body_vec[2], -1.0), 1.0))
        (ex, ey, ez), self._thrust_error_angle, corr = thrust_heading_rotation(
            att_body, self._att_target, _UP)
        g = self.gains
        accel_y = min(max(self.accel_max_rad_s2[2] / 2.0, ACCEL_Y_CONTROLLER_MIN),
                      ACCEL_Y_CONTROLLER_MAX)
        if g.rat_yaw.p != 0.0 and g.ang_yaw_p != 0.0:
            ez_max = min(inv_sqrt_controller(1.0 / g.rat_yaw.p, g.ang_yaw_p, accel_y),
                         YAW_MAX_ERROR_ANGLE)
            if abs(ez) > ez_max:
                ez = min(max(wrap_pi(ez), -ez_max), ez_max)
                self._att_target = quat_mul(quat_mul(att_body, corr),
                                            quat_from_rotation_vector((0.0, 0.0, ez)))
        return (ex, ey, ez)

    def _attitude_controller_run_quat(self, att_body: Quat, dt: float) -> None:
        """``attitude_controller_run_quat``: sqrt-controller angle P on the error, limited to
        ATC_RATE_*_MAX, plus the feed-forward rotated into the body, yaw blended out at large
        thrust-vector errors; the result is the rate PIDs' next target."""
        err = self._thrust_heading_rotation_angles(att_body)
        g = self.gains
        acc = self.accel_max_rad_s2
        lims = ((ACCEL_RP_CONTROLLER_MIN, ACCEL_RP_CONTROLLER_MAX),) * 2 + (
            (ACCEL_Y_CONTROLLER_MIN, ACCEL_Y_CONTROLLER_MAX),)
        corr = []
        for e, p, a, (lo, hi) in zip(err, (g.ang_rll_p, g.ang_pit_p, g.ang_yaw_p), acc, lims,
                                     strict=True):
            corr.append(sqrt_controller(e, p, min(max(a / 2.0, lo), hi), dt) if a != 0.0
                        else p * e)
        x, y, z = ang_vel_limit((corr[0], corr[1], corr[2]), *self.rate_max_rad_s)
        fx, fy, fz = quat_rotate(quat_mul(quat_conj(att_body), self._att_target),
                                 self._ang_vel_target)
        self._ff_scalar = 1.0
        e = self._thrust_error_angle
        if e > 2.0 * THRUST_ERROR_ANGLE:
            z = self._gyro[2]
        elif e > THRUST_ERROR_ANGLE:
            k = self._ff_scalar = 1.0 - (e - THRUST_ERROR_ANGLE) / THRUST_ERROR_ANGLE
            x, y, z = x + fx * k, y + fy * k, z + fz
            z = self._gyro[2] * (1.0 - k) + z * k
        else:
            x, y, z = x + fx, y + fy, z + fz
        self._rate_target = (x, y, z)

    # -- AC_AttitudeControl_Multi + AP_Motors
    def _set_throttle_out(self, throttle: float, att_body: Quat) -> None:
        """``set_throttle_out(throttle, apply_angle_boost=true)``: boost (ATC_ANGLE_BOOST), then
        ``set_throttle_avg_max(get_throttle_avg_max(max(boosted, throttle)))``."""
        g = self.gains
        t = throttle
        if g.angle_boost:
            w, x, y, z = att_body
            cos_tilt = 1.0 - 2.0 * (x * x + y * y)  # cos(roll) cos(pitch)
            t = throttle_boosted(throttle, cos_tilt, self._thrust_angle)
        self._throttle = min(max(t, 0.0), 1.0)
        ti = min(max(max(t, throttle), 0.0), 1.0)
        mix = g.thr_mix_max
        self._throttle_avg_max = max(ti, ti * max(0.0, 1.0 - mix) + g.mot_thst_hover * mix)

    def _rate_controller_and_motors(self, dt: float) -> Command:
        """``rate_controller_run`` (PIDs on the last target, I held while the mixer limited that
        axis) then ``output_armed_stabilizing`` and ``output_to_motors``."""
        lim = self.limits
        tgt, gyro = self._rate_target, self._gyro
        outs = []
        for i, (pid, limited) in enumerate(zip(self._pids, (lim.roll, lim.pitch, lim.yaw),
                                               strict=True)):
            u = pid.update(tgt[i], gyro[i], dt, limited)
            outs.append(u + pid.ff * (self._ff_scalar if i == 2 else 1.0))
        self.rate_out = (outs[0], outs[1], outs[2])
        g = self.gains
        motors, self.limits = mix_plus(outs[0], outs[1], outs[2], self._throttle,
                                       self._throttle_avg_max, g.mot_yaw_headroom)
        self.actuator = tuple(  # type: ignore[assignment]
            thrust_to_actuator(m, g.mot_thst_expo, g.mot_spin_min, g.mot_spin_max) for m in motors)
        self.motor_thrust = tuple(  # type: ignore[assignment]
            actuator_to_thrust(a, g.frame_prop_expo, g.mot_spin_min, g.mot_spin_max)
            for a in self.actuator)
        v = self.vehicle
        top = v.omega_max_rad_s ** 2
        osq = tuple(self.motor_thrust[k] * top for k in PLUS_ORDER)
        t, tx, ty, tz = allocation.forward(osq, v)  # type: ignore[arg-type]
        return Command(t, (tx, ty, tz))

