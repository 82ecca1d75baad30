# AscTec Pelican quadrotor (ENU world / FLU body, SI units).
# Source: Kuric, Osmic, Tahirovic, "Multirotor Aerial Vehicle modeling in Modelica",
# Modelica Conference 2017, Tables 2-3 (the paper's authors' own modelling framework).
# Omega_max = battery voltage / K_e = 11.1 V / 0.01 V s/rad = 1110 rad/s.
mass_kg: 1.32
gravity_m_s2: 9.81
arm_length_m: 0.211
thrust_coeff_n_s2: 9.9865e-6      # b, F_i = b Omega_i^2 (eq 1)
drag_coeff_nm_s2: 1.5978e-7       # d, M_i = d Omega_i^2 (eq 2)
ixx_kg_m2: 0.0128
iyy_kg_m2: 0.0128
izz_kg_m2: 0.0239
rotor_inertia_kg_m2: 4.3011e-5    # I_zzm, gyroscopic term of (20)-(21)
omega_max_rad_s: 1110.0
motor_time_constant_s: 0.0        # first-order motor lag (s); 0 = ideal motors
