# PX4 SIH quadrotor, airframe 10040_sihsim_quadx (ENU world / FLU body, SI units), the vehicle
# of the shared PX4 v1.15 SIH flights (../shared/data/logs, section 5 of its README).
# Source: PX4-Autopilot src/modules/simulation/simulator_sih/sih_params.c (defaults) and
# ROMFS/px4fmu_common/init.d-posix/airframes/10040_sihsim_quadx (quad X, rotors at (+-1, +-1)
# normalised, CA_ROTORn_KM +-0.05):
#   SIH_MASS 1.0 kg; SIH_IXX 0.025, SIH_IYY 0.025, SIH_IZZ 0.030 kg m^2;
#   SIH_T_MAX 5.0 N and SIH_Q_MAX 0.1 N m per rotor; SIH_L_ROLL = SIH_L_PITCH = 0.2 m
#   (half the distance between the left and right / front and rear motors); SIH_T_TAU 0.05 s;
#   gravity CONSTANTS_ONE_G 9.80665. Full-scale thrust 4 x 5 = 20 N, hover 9.80665 / 20 = 0.49
#   (MPC_THR_HOVER 0.5 in the airframe).
# This model is the paper's "+" quadrotor (rotor 1 left, 2 front, 3 right, 4 back). Its arm
# length is the "+" arm with SIH's X roll / pitch authority at hover: the X quad's largest roll
# torque at constant thrust is 0.2 m x (5 + 5) N = 2 N m; a "+" arm l gives l x 5 N, so
# l = 2 x SIH_L_ROLL = 0.4 m. Omega_max is a free choice (1000 rad/s): b = SIH_T_MAX /
# Omega_max^2, d = SIH_Q_MAX / Omega_max^2. SIH has no rotor inertia. SIH_T_TAU lags the thrust
# of each rotor; here it is the first-order lag of the rotor speed.
mass_kg: 1.0
gravity_m_s2: 9.80665
arm_length_m: 0.4
thrust_coeff_n_s2: 5.0e-6         # b = 5 N / (1000 rad/s)^2
drag_coeff_nm_s2: 1.0e-7          # d = 0.1 N m / (1000 rad/s)^2
ixx_kg_m2: 0.025
iyy_kg_m2: 0.025
izz_kg_m2: 0.030
rotor_inertia_kg_m2: 0.0
omega_max_rad_s: 1000.0
motor_time_constant_s: 0.05       # SIH_T_TAU
# Drag (PX4-Autopilot src/modules/simulation/simulator_sih/sih.cpp, generate_force_and_torques:
# _Fa_I = -_KDV * _v_I, "first order drag to slow down the aircraft", in the world frame and
# isotropic, so the same -KDV v in the body frame; _Ma_B = -_KDW * _w_B, "first order angular
# damper"), with the defaults of sih_params.c: SIH_KDV 1.0 N/(m/s), SIH_KDW 0.025 N m/(rad/s)
# (both in the shared ULogs' parameters).
drag_linear_n_s_m: [1.0, 1.0, 1.0]
damping_nm_s_rad: [0.025, 0.025, 0.025]
