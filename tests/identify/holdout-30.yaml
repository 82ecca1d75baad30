# A test vehicle with every parameter of the Pelican (params/vehicle.yaml) 30 % off, alternately
# up and down, for the identification tests (issue 25). The Pelican's motors are ideal (time
# constant 0) and it has no drag: a 30 % change of 0 is 0, so this vehicle gets a 30 ms motor
# lag and some rotational damping of its own, for the identification to find.
mass_kg: 1.716                    # 1.32 + 30 %
gravity_m_s2: 9.81
arm_length_m: 0.1477              # 0.211 - 30 %
thrust_coeff_n_s2: 1.298245e-5    # 9.9865e-6 + 30 %
drag_coeff_nm_s2: 1.11846e-7      # 1.5978e-7 - 30 %
ixx_kg_m2: 0.01664                # 0.0128 + 30 %
iyy_kg_m2: 0.00896                # 0.0128 - 30 %
izz_kg_m2: 0.03107                # 0.0239 + 30 %
rotor_inertia_kg_m2: 3.01077e-5   # 4.3011e-5 - 30 %
omega_max_rad_s: 777.0            # 1110 - 30 % (hover fraction 0.537)
motor_time_constant_s: 0.03
drag_linear_n_s_m: [0.3, 0.3, 0.3]
damping_nm_s_rad: [0.01, 0.01, 0.01]
