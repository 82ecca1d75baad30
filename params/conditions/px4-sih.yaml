# The real PX4 1.15 SIH SITL's world as its own logs show it (../shared/data/logs, section 6:
# three ULogs with SIH's ground truth, OFFBOARD segments of 27-54 s). Fly it with the vehicle
# whose airframe it is: `--vehicle px4-sihsim-quadx` (SIH_KDV / SIH_KDW drag are in that file).
# Every estimate number: `smc-log estimate ../shared/data/logs/px4-v1.15-sih-*.ulg`
# (vehicle_local_position / vehicle_attitude against SIH's *_groundtruth, ENU / FLU; ranges
# over the three flights in the comments).
description: "PX4 1.15 SIH EKF2 (GPS-aided, 8 Hz), slow 0.1-0.33 m / 0.1-0.36 m/s errors, independent in p and v; UDP link"
seed: 4
estimate:
  # white part: std of the residual after a 0.5 s moving average
  pos_sigma_m: [0.0035, 0.004, 0.003]       # 2.2-3.2 / 3.2-4.0 / 2.9 mm
  vel_sigma_m_s: [0.02, 0.022, 0.018]       # 11-22 / 20-23 / 17-18 mm/s
  att_sigma_rad: [0.0025, 0.0015, 0.005]    # 1.9-2.9 / 0.9-1.7 / 0.4-15 mrad
  rate_sigma_rad_s: [0.09, 0.042, 0.016]    # SIH gyro noise through the 40 Hz filter: 95-102 / 40-45 / 14-16 mrad/s
  # slow part: a Gauss-Markov error per axis, walk = std sqrt(2 / tau). The estimated velocity
  # is not the derivative of the estimated position (v_est - d p_est / dt: 0.15-0.22 / 0.25-0.40
  # m/s), which is what made the flown tracking error (87-89 % of its x-y variance)
  bias_time_constant_s: 4.0                 # 1/e times: position 2.9-7.9 s, velocity 2.6-6.0 s, attitude 2-10 s
  bias_order: 2                             # smooth: EKF2's output predictor (EKF2_TAU_POS / VEL 0.25 s)
  pos_bias_walk_m_sqrt_s: [0.071, 0.165, 0.233]     # std 72-139 / 182-263 / 299-343 mm
  vel_bias_walk_m_s_sqrt_s: [0.17, 0.22, 0.08]      # std 112-185 / 254-359 / 163-167 mm/s
  att_bias_walk_rad_sqrt_s: [0.013, 0.0078, 0.085]  # std 14-21 / 8-12 / 77-147 mrad (yaw resets in flight)
  lag_s: 0.0                                # attitude leads 2-5 ms (truth at 100 Hz); rates lag 6-10 ms
  # Not here: the means (frame offsets: x / y -0.17 / +0.18 m, equal to GPS against truth; the
  # z origin 1.56-2.06 m below the ground, the personality's SIM_LPOS_Z0), which move the
  # frame, not the tracking.
link:
  telemetry_latency_s: 0.003                # tlogs: LOCAL_POSITION_NED at 124.5 Hz, ATTITUDE 248 Hz,
  telemetry_jitter_s: 0.005                 #   receive jitter p99 11-18 ms after PX4's 0.5 % clock skew
  setpoint_latency_s: 0.003
  setpoint_jitter_s: 0.005
  loss_fraction: 0.005                      # UDP to SIH: 0.4-0.6 % lost (tlog sequence gaps)
