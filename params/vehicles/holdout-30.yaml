# A holdout vehicle for `smc-sim tune` (issue 25): every parameter of the Pelican
# (params/vehicle.yaml) 30 % off, alternately up (x 1.3) and down (x 0.7); the identification
# tests (tests/identify/identify_helpers.py) fly it with a motor lag, drag and damping added for
# the identification to find. Gravity is not a vehicle parameter and stays; the
# Pelican's motor time constant is 0 (ideal motors), and 30 % of 0 is 0.
# Hover: m g = 16.83 N of 4 b Omega_max^2 = 31.35 N, a hover fraction of 0.537 (the Pelican's
# 0.263): a heavier, weaker vehicle with the roll and pitch inertias 1.86 x apart.
mass_kg: 1.716                    # Pelican 1.32 x 1.3
gravity_m_s2: 9.81                # as the Pelican's (not a vehicle parameter)
arm_length_m: 0.1477              # Pelican 0.211 x 0.7
thrust_coeff_n_s2: 1.298245e-5    # Pelican 9.9865e-6 x 1.3
drag_coeff_nm_s2: 1.11846e-7      # Pelican 1.5978e-7 x 0.7
ixx_kg_m2: 0.01664                # Pelican 0.0128 x 1.3
iyy_kg_m2: 0.00896                # Pelican 0.0128 x 0.7
izz_kg_m2: 0.03107                # Pelican 0.0239 x 1.3
rotor_inertia_kg_m2: 3.01077e-5   # Pelican 4.3011e-5 x 0.7
omega_max_rad_s: 777.0            # Pelican 1110 x 0.7
motor_time_constant_s: 0.0        # Pelican 0 (x 0.7 or x 1.3: 0)
