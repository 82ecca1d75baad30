"""Typed, frozen parameter objects and the one validated YAML loader.

Every number the plant, the controllers, the simulator and the SITL use comes from ``params/``
through :func:`load`. Each field carries its unit and bounds in its metadata (see
:func:`~smc_offboard.core.params_check.spec`); a missing, unknown, mistyped or out-of-range key
raises one :class:`~smc_offboard.core.params_check.ParamError` that names the file and the key
path, e.g. ``params/scenarios/s1.yaml: trajectory.radius_m: must be > 0``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, TypeVar

from smc_offboard.core.params_check import (
    ParamError,
    Where,
    build,
    check_overrides,
    num,
    read_yaml,
    spec,
)

T = TypeVar("T")

#: Root of the shipped parameter files (repo checkout or installed data files).
PARAMS_DIR = Path(__file__).resolve().parents[3] / "params"


Vec3 = tuple[float, float, float]


# --------------------------------------------------------------------------------------------
# Vehicle
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class VehicleParams:
    """Quadrotor constants of eqs (1)-(25); AscTec Pelican values in ``params/vehicle.yaml``."""

    mass_kg: float = num("kg", 0.0, 100.0, lo_open=True)
    gravity_m_s2: float = num("m/s^2", 0.0, 20.0, lo_open=True)
    arm_length_m: float = num("m", 0.0, 5.0, lo_open=True, doc="l in (2), (5)")
    thrust_coeff_n_s2: float = num("N s^2", 0.0, 1.0, lo_open=True, doc="b: F_i = b Omega_i^2")
    drag_coeff_nm_s2: float = num("N m s^2", 0.0, 1.0, lo_open=True, doc="d: M_i = d Omega_i^2")
    ixx_kg_m2: float = num("kg m^2", 0.0, 10.0, lo_open=True)
    iyy_kg_m2: float = num("kg m^2", 0.0, 10.0, lo_open=True)
    izz_kg_m2: float = num("kg m^2", 0.0, 10.0, lo_open=True)
    rotor_inertia_kg_m2: float = num("kg m^2", 0.0, 1.0, doc="I_zzm, gyroscopic term of (20)-(21)")
    omega_max_rad_s: float = num("rad/s", 0.0, 1e5, lo_open=True, doc="motor speed limit")
    motor_time_constant_s: float = num("s", 0.0, 1.0, doc="first-order motor lag; 0 = ideal")
    drag_linear_n_s_m: Vec3 = num("N s/m", 0.0, 100.0, default=(0.0, 0.0, 0.0),
                                  doc="FLU body x, y, z: F_i = -k_i v_i (air-relative)")
    drag_quadratic_n_s2_m2: Vec3 = num("N s^2/m^2", 0.0, 100.0, default=(0.0, 0.0, 0.0),
                                       doc="FLU body x, y, z: F_i = -k_i |v_i| v_i")
    damping_nm_s_rad: Vec3 = num("N m s/rad", 0.0, 10.0, default=(0.0, 0.0, 0.0),
                                 doc="rotational damping about FLU x, y, z: M_i = -k_i omega_i")

    @property
    def hover_omega_sq(self) -> float:
        """Rotor speed squared at hover, Omega^2 = m g / (4 b) (rad^2/s^2)."""
        return self.mass_kg * self.gravity_m_s2 / (4.0 * self.thrust_coeff_n_s2)

    @property
    def hover_omega_rad_s(self) -> float:
        return math.sqrt(self.hover_omega_sq)

    @property
    def max_thrust_n(self) -> float:
        return 4.0 * self.thrust_coeff_n_s2 * self.omega_max_rad_s**2


# --------------------------------------------------------------------------------------------
# Controller gains
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Channels:
    """One positive value per controlled channel: altitude z and the Euler angles phi, theta,
    psi (the paper's c, beta and FOSMC's lambda are "positive constants")."""

    z: float = num("", 0.0, 1e6, lo_open=True)
    phi: float = num("", 0.0, 1e6, lo_open=True)
    theta: float = num("", 0.0, 1e6, lo_open=True)
    psi: float = num("", 0.0, 1e6, lo_open=True)

    def as_tuple(self) -> tuple[float, float, float, float]:
        return (self.z, self.phi, self.theta, self.psi)


@dataclass(frozen=True)
class FilterChannels(Channels):
    """Per-channel low-pass gains K >= 0 and time constants T >= 0 (T = 0: no filtering)."""

    z: float = num("", 0.0, 1e6)
    phi: float = num("", 0.0, 1e6)
    theta: float = num("", 0.0, 1e6)
    psi: float = num("", 0.0, 1e6)


@dataclass(frozen=True)
class PositionLoopParams:
    """x-y loop and flat mapping shared by all controllers (errata: "Flat mapping and x-y loop")."""

    kp_xy_1_s2: float = num("1/s^2", 0.0, 1e3, doc="a = p''_ref - kd e' - kp e")
    kd_xy_1_s: float = num("1/s", 0.0, 1e3)
    max_tilt_rad: float = num("rad", 0.0, 1.4, lo_open=True, doc="clamp on phi_ref, theta_ref")
    filter_omega_rad_s: float = num("rad/s", 0.0, 1e4, lo_open=True,
                                    doc="2nd-order command filter natural frequency")
    filter_zeta: float = num("", 0.0, 10.0, lo_open=True, doc="command filter damping")
    min_tilt_cos: float = num("", 0.0, 1.0, lo_open=True,
                              doc="floor on cos(phi)cos(theta) in the thrust law (37)")


@dataclass(frozen=True)
class SOSMCGains:
    """Eqs (26)-(45): sigma = e' + c |e|^1/2 sgn e, reaching law sigma' = -beta sgn sigma."""

    c: Channels
    beta: Channels
    reg_length_m: float = num("m", 0.0, 1.0, lo_open=True,
                              doc="delta of e (e^2+delta^2)^(-1/4) for z")
    reg_angle_rad: float = num("rad", 0.0, 1.0, lo_open=True, doc="delta for phi, theta, psi")


@dataclass(frozen=True)
class FOSMCGains:
    """FOSMC of ref. [31]: sigma = e' + lambda e, same reaching law and beta as SOSMC."""

    lam: Channels
    beta: Channels


@dataclass(frozen=True)
class HGAParams:
    """Eq (46): switching term low-pass filtered K/(T s + 1) while |sigma| <= sigma_d."""

    sigma_d: float = num("", 0.0, 1e3, lo_open=True)
    gain: FilterChannels = field(default_factory=lambda: FilterChannels(1, 1, 1, 1))
    time_constant_s: FilterChannels = field(default_factory=lambda: FilterChannels(1, 1, 1, 1))


@dataclass(frozen=True)
class SOSMCHGAGains:
    """SOSMC plus high-gain adaptation, eq (46)."""

    c: Channels
    beta: Channels
    reg_length_m: float = num("m", 0.0, 1.0, lo_open=True)
    reg_angle_rad: float = num("rad", 0.0, 1.0, lo_open=True)
    hga: HGAParams = field(default_factory=lambda: HGAParams(0.1))


# --------------------------------------------------------------------------------------------
# PX4 cascade (the autopilot's own loops; also the SITL's MC_* / MPC_* parameters)
# --------------------------------------------------------------------------------------------
def px4_param(name: str, unit: str, lo: float | None = None, hi: float | None = None, *,
              lo_open: bool = False, writable: bool = True, doc: str = "") -> Any:
    """A schema field exposed as MAVLink parameter ``name`` (at most 16 characters): the
    :func:`spec` metadata plus ``param`` (the name) and ``writable`` (PARAM_SET allowed), from
    which the SITL builds its parameter table."""
    return field(metadata={**spec(unit, lo, hi, lo_open=lo_open, doc=doc), "param": name,
                           "writable": writable})


@dataclass(frozen=True)
class AttitudeGains:
    """Attitude P (1/s) and rate PID; the rate loop outputs angular acceleration (tau = J a)."""

    roll_p: float = px4_param("MC_ROLL_P", "1/s", 0.0, 50.0)
    pitch_p: float = px4_param("MC_PITCH_P", "1/s", 0.0, 50.0)
    yaw_p: float = px4_param("MC_YAW_P", "1/s", 0.0, 50.0)
    rollrate_p: float = px4_param("MC_ROLLRATE_P", "1/s", 0.0, 500.0)
    rollrate_i: float = px4_param("MC_ROLLRATE_I", "1/s^2", 0.0, 500.0)
    rollrate_d: float = px4_param("MC_ROLLRATE_D", "", 0.0, 10.0)
    pitchrate_p: float = px4_param("MC_PITCHRATE_P", "1/s", 0.0, 500.0)
    pitchrate_i: float = px4_param("MC_PITCHRATE_I", "1/s^2", 0.0, 500.0)
    pitchrate_d: float = px4_param("MC_PITCHRATE_D", "", 0.0, 10.0)
    yawrate_p: float = px4_param("MC_YAWRATE_P", "1/s", 0.0, 500.0)
    yawrate_i: float = px4_param("MC_YAWRATE_I", "1/s^2", 0.0, 500.0)
    yawrate_d: float = px4_param("MC_YAWRATE_D", "", 0.0, 10.0)
    rate_int_lim_rad_s2: float = px4_param("MC_RATE_INT_LIM", "rad/s^2", 0.0, 1000.0)
    rollrate_max_deg_s: float = px4_param("MC_ROLLRATE_MAX", "deg/s", 0.0, 1800.0, lo_open=True)
    pitchrate_max_deg_s: float = px4_param("MC_PITCHRATE_MAX", "deg/s", 0.0, 1800.0,
                                           lo_open=True)
    yawrate_max_deg_s: float = px4_param("MC_YAWRATE_MAX", "deg/s", 0.0, 1800.0, lo_open=True)


@dataclass(frozen=True)
class PositionGains:
    """Position P (1/s) -> velocity PID -> acceleration, as PX4's mc_pos_control."""

    xy_p: float = px4_param("MPC_XY_P", "1/s", 0.0, 10.0)
    z_p: float = px4_param("MPC_Z_P", "1/s", 0.0, 10.0)
    xy_vel_p: float = px4_param("MPC_XY_VEL_P_ACC", "1/s", 0.0, 20.0)
    xy_vel_i: float = px4_param("MPC_XY_VEL_I_ACC", "1/s^2", 0.0, 20.0)
    xy_vel_d: float = px4_param("MPC_XY_VEL_D_ACC", "", 0.0, 10.0)
    z_vel_p: float = px4_param("MPC_Z_VEL_P_ACC", "1/s", 0.0, 30.0)
    z_vel_i: float = px4_param("MPC_Z_VEL_I_ACC", "1/s^2", 0.0, 30.0)
    z_vel_d: float = px4_param("MPC_Z_VEL_D_ACC", "", 0.0, 10.0)
    xy_vel_max_m_s: float = px4_param("MPC_XY_VEL_MAX", "m/s", 0.0, 30.0, lo_open=True)
    z_vel_max_up_m_s: float = px4_param("MPC_Z_VEL_MAX_UP", "m/s", 0.0, 10.0, lo_open=True)
    z_vel_max_dn_m_s: float = px4_param("MPC_Z_VEL_MAX_DN", "m/s", 0.0, 10.0, lo_open=True)
    tilt_max_deg: float = px4_param("MPC_TILTMAX_AIR", "deg", 0.0, 89.0, lo_open=True)
    acc_int_lim_m_s2: float = px4_param("MPC_ACC_INT_LIM", "m/s^2", 0.0, 20.0)
    vel_deriv_lp_hz: float = px4_param("MPC_VELD_LP", "Hz", 0.0, 500.0, lo_open=True,
                                       doc="low-pass cutoff of the velocity derivative (D term)")


@dataclass(frozen=True)
class PX4CascadeGains:
    """``params/gains/px4_cascade.yaml``: PX4's position -> attitude -> rate cascade."""

    attitude: AttitudeGains
    position: PositionGains


# --------------------------------------------------------------------------------------------
# ArduCopter's attitude controller (smc_offboard/autopilots/ardupilot_atc.py; ArduPilot names)
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ArduPilotRatePID:
    """One rate-loop AC_PID (``AC_PID::update_all``): ATC_RAT_<axis>_P/I/D/FF/IMAX/FLTT/FLTE/FLTD.

    Output is normalised motor command per rad/s of rate error (AC_AttitudeControl_Multi)."""

    p: float = px4_param("P", "1/(rad/s)", 0.0, 10.0)
    i: float = px4_param("I", "1/rad", 0.0, 10.0)
    d: float = px4_param("D", "s/rad", 0.0, 1.0)
    ff: float = px4_param("FF", "1/(rad/s)", 0.0, 10.0)
    imax: float = px4_param("IMAX", "", 0.0, 1.0)
    fltt_hz: float = px4_param("FLTT", "Hz", 0.0, 1000.0, doc="target low-pass, 0 = off")
    flte_hz: float = px4_param("FLTE", "Hz", 0.0, 1000.0, doc="error low-pass, 0 = off")
    fltd_hz: float = px4_param("FLTD", "Hz", 0.0, 1000.0, doc="derivative low-pass, 0 = off")


@dataclass(frozen=True)
class ArduCopterATCGains:
    """``params/gains/ardupilot_atc.yaml``: AC_AttitudeControl(_Multi), AP_MotorsMatrix /
    AP_MotorsMulticopter and INS parameters of ArduCopter, in ArduPilot's own units."""

    rat_rll: ArduPilotRatePID = field(metadata={"param_prefix": "ATC_RAT_RLL_"})
    rat_pit: ArduPilotRatePID = field(metadata={"param_prefix": "ATC_RAT_PIT_"})
    rat_yaw: ArduPilotRatePID = field(metadata={"param_prefix": "ATC_RAT_YAW_"})
    ang_rll_p: float = px4_param("ATC_ANG_RLL_P", "1/s", 0.0, 50.0)
    ang_pit_p: float = px4_param("ATC_ANG_PIT_P", "1/s", 0.0, 50.0)
    ang_yaw_p: float = px4_param("ATC_ANG_YAW_P", "1/s", 0.0, 50.0)
    accel_r_max_cdss: float = px4_param("ATC_ACCEL_R_MAX", "cdeg/s^2", 0.0, 180000.0,
                                        doc="0 = no acceleration limit / shaping")
    accel_p_max_cdss: float = px4_param("ATC_ACCEL_P_MAX", "cdeg/s^2", 0.0, 180000.0)
    accel_y_max_cdss: float = px4_param("ATC_ACCEL_Y_MAX", "cdeg/s^2", 0.0, 72000.0)
    rate_r_max_degs: float = px4_param("ATC_RATE_R_MAX", "deg/s", 0.0, 1080.0, doc="0 = off")
    rate_p_max_degs: float = px4_param("ATC_RATE_P_MAX", "deg/s", 0.0, 1080.0)
    rate_y_max_degs: float = px4_param("ATC_RATE_Y_MAX", "deg/s", 0.0, 1080.0)
    input_tc_s: float = px4_param("ATC_INPUT_TC", "s", 0.0, 1.0)
    rate_ff_enab: int = px4_param("ATC_RATE_FF_ENAB", "", 0, 1)
    angle_boost: int = px4_param("ATC_ANGLE_BOOST", "", 0, 1)
    thr_mix_max: float = px4_param("ATC_THR_MIX_MAX", "", 0.5, 0.9)
    acro_rp_rate_tc_s: float = px4_param("ACRO_RP_RATE_TC", "s", 0.0, 1.0,
                                         doc="roll/pitch rate-input time constant (all modes)")
    pilot_y_rate_tc_s: float = px4_param("PILOT_Y_RATE_TC", "s", 0.0, 1.0)
    mot_thst_expo: float = px4_param("MOT_THST_EXPO", "", -1.0, 1.0)
    mot_thst_hover: float = px4_param("MOT_THST_HOVER", "", 0.125, 0.6875)
    mot_spin_min: float = px4_param("MOT_SPIN_MIN", "", 0.0, 0.3)
    mot_spin_max: float = px4_param("MOT_SPIN_MAX", "", 0.9, 1.0)
    mot_yaw_headroom: float = px4_param("MOT_YAW_HEADROOM", "PWM", 0.0, 500.0)
    ins_gyro_filter_hz: float = px4_param("INS_GYRO_FILTER", "Hz", 0.0, 256.0, doc="0 = off")
    frame_prop_expo: float = num("", -1.0, 1.0, doc="the rotors' own thrust curve (SIM_Frame "
                                 "Model.propExpo); not a parameter of the autopilot")


@dataclass(frozen=True)
class SOSMCHWGains:
    """``sosmc_hw``: the paper's surfaces (27), (40) with a super-twisting reaching law, motor
    limits and a robust Euler-rate observer (:mod:`smc_offboard.control.sosmc_hw`, eqs H1-H12)."""

    c: Channels
    reg_length_m: float = num("m", 0.0, 1.0, lo_open=True, doc="delta of sig(e) for z")
    reg_angle_rad: float = num("rad", 0.0, 1.0, lo_open=True, doc="delta for phi, theta, psi")
    lipschitz: Channels = field(default_factory=lambda: Channels(1, 1, 1, 1))
    """L: bound on |d'| of the disturbance in sigma' (m/s^3, rad/s^3); k1 = a sqrt L, k2 = b L."""
    v_max: Channels = field(default_factory=lambda: Channels(1, 1, 1, 1))
    """Bound on the super-twisting integral (m/s^2, rad/s^2): the largest disturbance held."""
    k1_factor: float = num("", 0.0, 100.0, lo_open=True, default=1.5, doc="k1 = k1_factor sqrt L")
    k2_factor: float = num("", 0.0, 100.0, lo_open=True, default=1.1, doc="k2 = k2_factor L")
    layer_z_m_s: float = num("m/s", 0.0, 10.0, default=0.0,
                             doc="boundary layer of sig, sgn in the z law (0: exact STA)")
    layer_angle_rad_s: float = num("rad/s", 0.0, 10.0, default=0.0,
                                   doc="boundary layer for phi, theta, psi")
    observer_lipschitz_rad_s3: float = num("rad/s^3", 0.0, 1e4, lo_open=True, default=10.0,
                                           doc="bound on |delta'| of the kinematic disturbance")
    thrust_min_frac: float = num("", 0.0, 0.5, default=0.1, doc="T >= this x T_max")
    thrust_max_frac: float = num("", 0.5, 1.0, default=0.9, doc="T <= this x T_max")
    yaw_reserve_frac: float = num("", 0.0, 0.9, default=0.2,
                                  doc="share of the roll/pitch room kept for yaw")
    xy_kp_1_s2: float = num("1/s^2", 0.0, 1e3, default=4.0, doc="x-y loop P (a = ... - kp e)")
    xy_kd_1_s: float = num("1/s", 0.0, 1e3, default=4.0, doc="x-y loop D")
    obs_pos_bw_rad_s: float = num("rad/s", 0.0, 1e4, lo_open=True, default=3.0,
                                  doc="translational observer: position correction bandwidth")
    obs_vel_bw_rad_s: Vec3 = num("rad/s", 0.0, 1e4, lo_open=True, default=(5.0, 5.0, 15.0),
                                 doc="velocity / disturbance double pole, x y z")
    obs_dist_max_m_s2: float = num("m/s^2", 0.0, 20.0, default=5.0,
                                   doc="bound on the observed acceleration disturbance")
    dist_feedforward: Vec3 = num("", 0.0, 1.0, default=(1.0, 1.0, 0.0),
                                 doc="share of the observed disturbance fed forward, x y z")
    obs_vel_bias_bw_rad_s: float = num("rad/s", 0.0, 1e3, default=0.0,
                                       doc="measured velocity's slow bias from the position "
                                           "(H15b); 0: the velocity is trusted at all frequencies")
    drag_model: bool = field(default=False, metadata={
        "doc": "the vehicle file's drag in the observer's and the loops' acceleration (H13b)"})
    loop_delay_s: float = num("s", 0.0, 1.0, default=0.0,
                              doc="delay beyond the hold: estimate lag, link, motors")
    delay_margin: float = num("", 0.0, 1.0, lo_open=True, default=1.0,
                              doc="near-zero linear gain x (dt/2 + delay) at most this")


#: Controller name (CLI, metrics JSON) -> gains class; the file is ``params/gains/<name>.yaml``.
GAINS_CLASSES: dict[str, type] = {
    "sosmc": SOSMCGains,
    "fosmc": FOSMCGains,
    "sosmc_hga": SOSMCHGAGains,
    "sosmc_hw": SOSMCHWGains,
    "px4_cascade": PX4CascadeGains,
}


# --------------------------------------------------------------------------------------------
# The offboard's flight envelope
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class EnvelopeParams:
    """``params/envelope.yaml``: the limits beyond which ``smc-offboard`` hands the vehicle to the
    autopilot's own position hold; heights and the fence about the take-off point."""

    max_tilt_deg: float = num("deg", 0.0, 90.0, lo_open=True)
    max_body_rate_deg_s: float = num("deg/s", 0.0, 5000.0, lo_open=True, doc="|omega|")
    min_altitude_m: float = num("m", -100.0, 1e4, doc="above the take-off point; scenario only")
    max_altitude_m: float = num("m", 0.0, 1e4, lo_open=True, doc="above the take-off point")
    fence_radius_m: float = num("m", 0.0, 1e5, lo_open=True, doc="cylinder: horizontal radius")
    fence_half_x_m: float = num("m", 0.0, 1e5, lo_open=True, doc="box: |east| at most")
    fence_half_y_m: float = num("m", 0.0, 1e5, lo_open=True, doc="box: |north| at most")
    max_tracking_error_m: float = num("m", 0.0, 1e4, lo_open=True, doc="|p - p_ref|, scenario")
    tracking_hold_s: float = num("s", 0.0, 60.0, doc="... held longer than this")
    saturation_hold_s: float = num("s", 0.0, 60.0, doc="thrust pinned at one end longer than this")
    fence: Literal["cylinder", "box"] = field(default="cylinder", metadata=spec(
        "", doc="cylinder (fence_radius_m) or box (fence_half_x_m, fence_half_y_m)"))


# --------------------------------------------------------------------------------------------
# Scenarios
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class HelixTrajectory:
    """Scenario-1 climbing helix: (x0 + r cos wt, y0 + r sin wt, z0 + vz t)."""

    kind: Literal["helix"]
    radius_m: float = num("m", 0.0, 1e3)
    omega_rad_s: float = num("rad/s", -100.0, 100.0)
    center_enu_m: Vec3 = num("m", -1e4, 1e4, default=(0.0, 0.0, 0.0))
    z0_m: float = num("m", -1e4, 1e4, default=0.0)
    climb_m_s: float = num("m/s", -100.0, 100.0, default=0.0)
    yaw_rad: float = num("rad", -math.pi, math.pi, default=0.0)


@dataclass(frozen=True)
class VivianiTrajectory:
    """Viviani's curve ("Vivian"): (a(1+cos s), a sin s, z0 + 2a sin(s/2)), s = w t."""

    kind: Literal["viviani"]
    a_m: float = num("m", 0.0, 1e3)
    omega_rad_s: float = num("rad/s", -100.0, 100.0)
    z0_m: float = num("m", -1e4, 1e4, default=0.0)
    yaw_rad: float = num("rad", -math.pi, math.pi, default=0.0)


@dataclass(frozen=True)
class HoverTrajectory:
    """A fixed point with fixed yaw."""

    kind: Literal["hover"]
    pos_enu_m: Vec3 = num("m", -1e4, 1e4)
    yaw_rad: float = num("rad", -math.pi, math.pi, default=0.0)


Trajectory = HelixTrajectory | VivianiTrajectory | HoverTrajectory


@dataclass(frozen=True)
class InitialState:
    """Initial condition relative to the reference at t = 0."""

    pos_offset_enu_m: Vec3 = num("m", -1e4, 1e4, default=(0.0, 0.0, 0.0))
    at_reference_velocity: bool = False
    euler_rad: Vec3 = num("rad", -math.pi, math.pi, default=(0.0, 0.0, 0.0))
    rates_flu_rad_s: Vec3 = num("rad/s", -100.0, 100.0, default=(0.0, 0.0, 0.0))


@dataclass(frozen=True)
class PulseDisturbance:
    """d(t) = amplitude for start <= t < stop (d3 = s(t) - s(t-1)), added to the channels."""

    kind: Literal["pulse"]
    amplitude: float = num("channel unit/s", -1e4, 1e4)
    start_s: float = num("s", 0.0, 1e6)
    stop_s: float = num("s", 0.0, 1e6)
    channels: tuple[int, ...] = num("paper eq number", 14, 25)


@dataclass(frozen=True)
class SineDisturbance:
    """d(t) = amplitude sin(omega t + phase) (d4 = 2.5 sin 3t), added to the channels."""

    kind: Literal["sine"]
    amplitude: float = num("channel unit/s", -1e4, 1e4)
    omega_rad_s: float = num("rad/s", 0.0, 1e4)
    channels: tuple[int, ...] = num("paper eq number", 14, 25)
    phase_rad: float = num("rad", -math.pi, math.pi, default=0.0)


Disturbance = PulseDisturbance | SineDisturbance


@dataclass(frozen=True)
class Scenario:
    """One simulation study: trajectory, initial state, disturbances, duration, step."""

    name: str
    description: str
    duration_s: float = num("s", 0.0, 1e5, lo_open=True)
    ts_s: float = num("s", 0.0, 0.1, lo_open=True, doc="plant and control step (paper: 1 ms)")
    trajectory: Trajectory = field(default_factory=lambda: HoverTrajectory("hover", (0, 0, 1)))
    initial: InitialState = field(default_factory=InitialState)
    disturbances: tuple[Disturbance, ...] = ()
    plant: dict[str, Any] = field(default_factory=dict)
    """Overrides of vehicle fields for the plant only (model uncertainty); checked by
    :func:`plant_params`."""


# --------------------------------------------------------------------------------------------
# Loader
# --------------------------------------------------------------------------------------------
def load(path: str | Path, cls: type[T]) -> T:
    """Load and validate ``path`` into the frozen dataclass ``cls``."""
    p = Path(path)
    raw = read_yaml(p)
    if raw is None:
        raise ParamError(f"{p}: file is empty")
    obj = build(cls, raw, Where(str(p)))
    if isinstance(obj, Scenario):
        _check_scenario(obj, Where(str(p)))
    return obj


def _check_scenario(sc: Scenario, where: Where) -> None:
    for i, d in enumerate(sc.disturbances):
        w = where.key("disturbances").item(i)
        if isinstance(d, PulseDisturbance) and d.stop_s < d.start_s:
            raise w.key("stop_s").error("must be >= start_s")
        if not d.channels:
            raise w.key("channels").error("must not be empty")
    check_overrides(VehicleParams, sc.plant, where.key("plant"))


def plant_params(vehicle: VehicleParams, scenario: Scenario, source: str | Path = "") -> (
        VehicleParams):
    """The plant's vehicle: ``vehicle`` with the scenario's ``plant:`` overrides applied."""
    if not scenario.plant:
        return vehicle
    where = Where(str(source or scenario.name), "plant")
    return dataclasses.replace(vehicle, **check_overrides(VehicleParams, scenario.plant, where))


# --------------------------------------------------------------------------------------------
# The shipped files
# --------------------------------------------------------------------------------------------
def scenario_path(name_or_path: str, params_dir: Path = PARAMS_DIR) -> Path:
    """``s1`` -> ``params/scenarios/s1.yaml``; a .yaml path or an existing file is taken as
    is; an unknown name lists the known ones."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.is_file():
        return p
    path = params_dir / "scenarios" / f"{name_or_path}.yaml"
    if not path.is_file():
        known = ", ".join(sorted(q.stem for q in (params_dir / "scenarios").glob("*.yaml")))
        raise ParamError(f"unknown scenario {name_or_path!r} (known: {known or 'none'}; or a "
                         f".yaml path)")
    return path


def vehicle_path(name_or_path: str | None = None, params_dir: Path = PARAMS_DIR) -> Path:
    """None -> ``params/vehicle.yaml`` (the paper's Pelican); a name -> ``params/vehicles/
    NAME.yaml`` (e.g. ``ardupilot-quad``); a .yaml path or an existing file as is; an unknown
    name lists the known ones."""
    if name_or_path is None:
        return params_dir / "vehicle.yaml"
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.is_file():
        return p
    path = params_dir / "vehicles" / f"{name_or_path}.yaml"
    if not path.is_file():
        known = ", ".join(sorted(q.stem for q in (params_dir / "vehicles").glob("*.yaml")))
        raise ParamError(f"unknown vehicle {name_or_path!r} (known: {known or 'none'}; or a "
                         f".yaml path)")
    return path


def load_vehicle(params_dir: Path = PARAMS_DIR, vehicle: str | None = None) -> VehicleParams:
    """The vehicle file: ``params/vehicle.yaml`` or the named/given one (:func:`vehicle_path`)."""
    return load(vehicle_path(vehicle, params_dir), VehicleParams)


def load_scenario(name_or_path: str, params_dir: Path = PARAMS_DIR) -> Scenario:
    return load(scenario_path(name_or_path, params_dir), Scenario)


def load_position_loop(params_dir: Path = PARAMS_DIR) -> PositionLoopParams:
    return load(params_dir / "position_loop.yaml", PositionLoopParams)


def load_ardupilot_atc(params_dir: Path = PARAMS_DIR) -> ArduCopterATCGains:
    """``params/gains/ardupilot_atc.yaml``: ArduCopter's attitude controller (not a
    :data:`GAINS_CLASSES` controller: it runs inside the SITL's ArduPilot personality)."""
    return load(params_dir / "gains" / "ardupilot_atc.yaml", ArduCopterATCGains)


def load_envelope(path: Path | None = None, params_dir: Path = PARAMS_DIR) -> EnvelopeParams:
    """``params/envelope.yaml`` (or ``path``), with the altitude band checked."""
    p = path if path is not None else params_dir / "envelope.yaml"
    env = load(p, EnvelopeParams)
    if not env.min_altitude_m < env.max_altitude_m:
        raise Where(str(p)).key("min_altitude_m").error("must be < max_altitude_m")
    return env


def load_gains(controller: str, params_dir: Path = PARAMS_DIR) -> Any:
    if controller not in GAINS_CLASSES:
        raise ParamError(f"unknown controller {controller!r} (one of {', '.join(GAINS_CLASSES)})")
    return load(params_dir / "gains" / f"{controller}.yaml", GAINS_CLASSES[controller])


def replace_checked(obj: T, changes: dict[str, Any], source: str = "") -> T:
    """``obj`` (a frozen params dataclass) with ``changes`` applied, each key checked as the
    loader checks a file key (known, type, bounds); e.g. the SITL's PARAM_SET."""
    where = Where(source or type(obj).__name__)
    return dataclasses.replace(obj, **check_overrides(type(obj), changes, where))  # type: ignore[type-var]
