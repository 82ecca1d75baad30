# sosmc_hw: the paper's second-order surfaces with a continuous, saturation-aware super-twisting
# reaching law, for real motors behind a MAVLink link (src/smc_offboard/control/sosmc_hw.py,
# equations H1-H17 of its docstring). Tuned with `smc-sim bench` at 250 Hz, motors,
# euler_rates=differentiated, against px4_cascade (ideal, px4-ekf, windy, field).

# Surfaces (H1), as the paper's (27)/(40): sigma = e' + c sig(e). On the manifold the error
# decelerates at c^2/2 (H2): z 2 m/s^2 (the paper's c_z = 17 asks 144 m/s^2, far beyond the
# 0..49 N actuator: the source of its bang-bang thrust), phi/theta 12.5 rad/s^2 (the paper's
# c = 5 fits the 85 rad/s^2 of roll authority at hover), psi 3.1 rad/s^2 (the yaw authority at
# hover is ~8.7 rad/s^2; the paper's c_psi = 10 would ask 50).
c:          {z: 2.0, phi: 5.0, theta: 5.0, psi: 2.5}
reg_length_m: 0.01        # delta of sig(e) (paper's regularisation, errata), widened per H12
reg_angle_rad: 0.01

# Super-twisting (H4-H6), k1 = 1.5 sqrt(L), k2 = 1.1 L (Levant 1998; stability of exactly this
# setting: Seeber & Horn 2017). L bounds |d'| of the disturbance in sigma':
#  z: d3 is a 1 m/s^2 step (not Lipschitz: a transient), mass/thrust errors are constant,
#     vertical gusts ~1 m/s^2 at ~1 rad/s; L = 5 m/s^3 keeps the s1 climb's thrust in 8-20 N.
#  phi, theta: d4 seen in Psi'' is 7.5 cos 3t + 2.5 sin 3t, |d'| <= 23.7 rad/s^3; L = 60 gives
#     k2 = 66 > 2.5 x that, which 50 Hz behind a 15 ms link needs (L = 30 diverges there).
#  psi: d4 on R' only, |d'| = 7.5; L = 10.
lipschitz:  {z: 5.0, phi: 60.0, theta: 60.0, psi: 10.0}
# |v| <= v_max (H6): the largest disturbance the integral holds. z: 15 % mass + 3 % thrust
# + battery sag ~ 2 m/s^2, d3 1 m/s^2 -> 5. phi/theta: d4 ~ 8 rad/s^2 plus a 1 cm CoG offset
# (~11 rad/s^2 on pitch) -> 25. psi: 2.5 rad/s^2 of d4 -> 10.
v_max:      {z: 5.0, phi: 25.0, theta: 25.0, psi: 10.0}
k1_factor: 1.5
k2_factor: 1.1
layer_z_m_s: 0.0          # boundary layers beyond the delay floor of H12 (0: none)
layer_angle_rad_s: 0.0

# Robust exact differentiator for the kinematic disturbance of (23)-(25) (H9-H11):
# d4 on phi', theta' is 2.5 sin 3t rad/s, |delta'| <= 7.5 rad/s^2 -> L = 10.
observer_lipschitz_rad_s3: 10.0

# Actuator envelope (H7-H8): thrust within 10-90 % of T_max = 4 b Omega_max^2 = 49.2 N, so that
# at the extremes roll/pitch keep 10 % of full scale; roll/pitch leave 20 % of their room to yaw.
thrust_min_frac: 0.1
thrust_max_frac: 0.9
yaw_reserve_frac: 0.2

# x-y loop (H16): a = p''_ref - kd e' - kp e - d_hat on the observed state, flat map of
# flatmap.py (omega_n = 3 rad/s, zeta = 1; the shared loop's 4/4 is omega_n = 2).
xy_kp_1_s2: 9.0
xy_kd_1_s: 6.0

# Translational observer (H13-H15): position corrected at 5 rad/s (EKF position noise 3-5 mm
# white plus a slow error; 3 rad/s before H15b), velocity/disturbance double pole 10 rad/s in
# x-y (below the attitude loop's ~12-20 rad/s, so the disturbance feed-forward does not fight
# it) and 15 rad/s in z (the s3 kinematic coupling oscillates at 3 rad/s).
obs_pos_bw_rad_s: 5.0
obs_vel_bw_rad_s: [10.0, 10.0, 15.0]
obs_dist_max_m_s2: 5.0
dist_feedforward: [1.0, 1.0, 0.0]   # x, y: fed forward (wind); z: left to the STA integral
# (H15b) the measured velocity's slow bias, from the position: critically damped with the
# position correction at w_b = obs_pos_bw / 2. An EKF's velocity that disagrees with its own
# position (PX4 SIH's EKF2: 0.15-0.4 m/s over 2-6 s, 85 % of the tracking error's power below
# 0.1 Hz; ArduCopter SITL's EKF3: a constant -2 cm/s) is then not followed below ~2 rad/s.
# On px4-sih's velocity error alone (smc-sim viviani, px4-sihsim-quadx, seeds 4-6): x / y RMSE
# 0.16-0.19 / 0.27-0.60 m without it, 0.05-0.07 / 0.07-0.09 at (3, 1.5), 0.03-0.04 / 0.045-0.05
# at (5, 2.5), 0.03 / 0.03 at (8, 4). 0 is the law as flown on the real autopilots on 2026-12-24
# (../shared/data/logs, section 6), with obs_pos_bw 3.
obs_vel_bias_bw_rad_s: 2.5
# (H13b) the vehicle file's drag (drag_linear_n_s_m, drag_quadratic_n_s2_m2) as a model term of
# the observer and the loops: fed forward, so the observer's d holds only what the file lacks.
drag_model: true

# Delay floor of the near-zero linear gains (H12): slope <= delay_margin / (dt/2 + loop_delay).
# loop_delay: px4-ekf's estimate lag 5 ms + telemetry 3-8 ms + setpoint 2-7 ms ~ 15 ms.
# delay_margin 0.3: with both linear slopes at a, L(s) = a(2s + a)/s^2 e^(-s tau) has its
# crossover at 2.06 a; 0.3 keeps ~30 deg of phase margin after the integral's 13 deg.
loop_delay_s: 0.015
delay_margin: 0.3
