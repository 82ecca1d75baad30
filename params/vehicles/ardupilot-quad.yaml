# ArduPilot SITL's default multicopter ("quad": QUAD/PLUS, FRAME_CLASS 1 / FRAME_TYPE 0) as this
# project's plant (ENU world / FLU body, SI units, F_i = b Omega_i^2, Omega_i <= Omega_max).
# Sources: libraries/SITL/SIM_Frame.h/.cpp (default Model) and SIM_Motor.cpp of ArduPilot master;
# checked against ../shared/data/logs/arducopter-sitl-smc-offboard-rates-s1.bin (ArduCopter SITL,
# master of 2025-05-02; the fits below are pinned by tests/sitl/test_ardupilot_atc.py and
# tests/sitl/test_ardupilot_replay.py on that log).
#
# Thrust: SIM_Frame::init sets velocity_max = v_hover / sqrt(hoverThrOut), so a rotor at full
# command gives (m g / 4) / hoverThrOut = 3.0 * 9.80665 / (4 * 0.39) = 18.859 N; SIM_Motor's
# thrust is T_max ((1-e) c + e c^2) of the command c in MOT_SPIN_MIN..MAX, which ArduCopter's
# thrust_to_actuator (MOT_THST_EXPO = e = 0.65) inverts, so rotor thrust = 18.859 N x the mixer's
# 0..1 output ("full-scale thrust" = 4 x 18.859 = 75.4 N, hover at 0.39 of it = CTUN.ThH 0.39).
# Here that is b Omega_max^2 = 18.859 N. The SITL models no rotor speed (ESC.RPM is 0 in the log),
# so only b Omega_max^2 and d Omega_max^2 matter: Omega_max = 1381 rad/s is the value the shared
# flight's vehicle file used, b = 18.859 / 1381^2.
mass_kg: 3.0                      # SIM_Frame Model.mass
gravity_m_s2: 9.80665             # AP_Math GRAVITY_MSS
arm_length_m: 0.35                # SIM_Motor::calculate_forces: arm = diagonal_size (0.35 m) along the
                                  #   motor angle; roll accel per unit ATC roll output 0.35 x 18.859 /
                                  #   0.02297 = 287 rad/s^2, log fit 275 (RATE.ROut vs dR/dt)
thrust_coeff_n_s2: 9.8884e-6      # b = 18.859 N / 1381^2
drag_coeff_nm_s2: 2.4087e-7       # d: yaw accel per unit ATC yaw output 2 (d/b) 18.859 / Izz = 20.0
                                  #   rad/s^2, the log fit (RATE.YOut vs dY/dt, full throttle, n = 1813,
                                  #   r^2 0.975); SIM_Motor has no d Omega^2 law to copy
ixx_kg_m2: 0.022969               # SIM_Frame, no moment_of_inertia in the model: m 0.25 (diag/2)^2
iyy_kg_m2: 0.022969               # same (pitch log fit 271 rad/s^2 per unit vs 287)
izz_kg_m2: 0.045938               # m 0.5 (diag/2)^2
rotor_inertia_kg_m2: 0.0          # SIM_Motor has no rotor gyroscopic term
omega_max_rad_s: 1381.0           # see above (only b Omega_max^2 is physical here)
motor_time_constant_s: 0.0        # SIM_Frame Model.slew_max 150/s: a 0.1 command step takes 0.7 ms,
                                  #   below one 2.5 ms ArduCopter loop
# Drag (SIM_Frame.cpp Frame::init / calculate_forces, SIM_Motor.cpp Motor::calculate_forces).
# Frame::init splits the reference drag m g tan(refAngle 45 deg) = 29.42 N at refSpd 15.08 m/s
# into momentum drag and areaCd: with air density 1.1568 kg/m^3 (ISA at refAlt 593 m), disc_area
# 0.385 m^2 and mdrag_coef 0.2, momentum drag is 6.49 N at refSpd and areaCd = 0.1743 m^2 (the
# SITL prints the same as "Suggested EK3_DRAG_BCOEF_* = 17.209, EK3_DRAG_MCOEF = 0.209").
# Per body axis calculate_forces subtracts areaCd 0.5 rho v|v| (quadratic: 0.101 N s^2/m^2);
# each motor subtracts momentum drag mdrag sqrt(rho A / 4) v (sqrt|T|...), linear in v, at hover
# thrust 0.724 N s/m per axis. SIM_Motor also reduces thrust by the climb inflow 0.5 rho A_eff
# v_in^2 (climb only: half of its 0.051 is added to z's quadratic term). Rotational damping:
# rot_accel -= gyro radians(400) / terminal_rotation_rate (refRotRate 120), 0.0582 1/s times
# the inertia, plus the momentum drag of each rotor's own velocity omega x r, whose torque
# SIM_Motor takes after the drag: 1.9 1/s at hover (the replay of the shared flight,
# tests/sitl/test_ardupilot_replay.py and the README's "What decided the overshoots"), 0.0444 /
# 0.0444 / 0.0887 N m s/rad. Checked against the section-6 DataFlash logs (IMU.Acc x m against
# SIM2's body velocity): -0.727 v - 0.093 v|v| (x), -0.719 v - 0.122 v|v| (y), r^2 0.9996 /
# 0.9993.
drag_linear_n_s_m: [0.724, 0.724, 0.724]
drag_quadratic_n_s2_m2: [0.101, 0.101, 0.126]
damping_nm_s_rad: [0.0457, 0.0457, 0.0914]
