# The real ArduCopter SITL's world (4.7.0-dev, --model quad) as its own logs show it
# (../shared/data/logs, section 6: two DataFlash logs with the simulator's truth SIM / SIM2, the
# GUIDED segment). Fly it with `--vehicle ardupilot-quad` (SIM_Frame's drag is in that file).
# Every estimate number: `smc-log estimate ../shared/data/logs/arducopter-sitl-sosmc_hw-*.bin`
# (EKF3 against SIM2, ENU / FLU; the two flights in the comments).
description: "ArduCopter SITL EKF3 (GPS 5 Hz, no GPS noise), mm-level errors, a -2 cm/s velocity offset; +5.6 % thrust; TCP link"
seed: 5
estimate:
  pos_sigma_m: [0.0003, 0.0003, 0.0003]     # white 0.1-0.2 mm
  vel_sigma_m_s: [0.0003, 0.0003, 0.0003]   # white 0.1 mm/s
  att_sigma_rad: [0.0001, 0.0001, 0.001]    # white 0.1 / 0.1 / 0.9-1.3 mrad
  bias_time_constant_s: 3.5                 # the command's one tau: 4.8 / 2.2 s
  pos_bias_walk_m_sqrt_s: [0.0098, 0.0069, 0.0066]  # .0095-.0100 / .0056-.0082 / .0065-.0067
  vel_bias_walk_m_s_sqrt_s: [0.016, 0.006, 0.0014]  # .011-.021 / .0046-.0077 / .0010-.0017
  att_bias_walk_rad_sqrt_s: [0.0004, 0.0009, 0.0114]  # .0004 / .0006-.0011 / .0109-.0118
  # constant: EKF3's velocity disagrees with its own position, mean(v_est) minus the estimated
  # position's displacement rate -0.023 / -0.016 m/s over the scored phase of the rates flight
  # (`smc-log estimate`'s inconsistency: -0.017 / -0.014 and -0.010 / -0.014 over the whole
  # GUIDED windows, climb included; the truth's is 0; the velocity is -10..-17 / -13..-14 mm/s
  # off the truth while the
  # position error drifts): modelled as a velocity offset on an exact position, it holds the
  # x-y loop e = -b (kd / kp + 1 / w_p) off, which was 74-84 % of the flown x-y RMSE in the
  # rates flight; attitude +2.1..2.7 / -1.0..-1.5 / -20..-24 mrad (ENU: roll, pitch, yaw)
  vel_offset_m_s: [-0.023, -0.016, 0.0]
  att_offset_rad: [0.0024, -0.0013, -0.022]
  lag_s: 0.0                                # attitude 0; position / velocity 0-50 ms, not identified
link:
  telemetry_latency_s: 0.002                # tlogs: state at 250 Hz, receive jitter < 3 ms p95,
  telemetry_jitter_s: 0.003                 #   setpoints every 5.8 ms (p50), no loss (TCP)
  setpoint_latency_s: 0.002
  setpoint_jitter_s: 0.003
motors:
  # SIM_Frame / ArduCopter's battery and air-density compensation: the flown hover took 27.85 N
  # of commanded thrust for m g = 29.42 N (GUIA.Thrust 0.369 against MOT_THST_HOVER 0.39)
  thrust_coeff_error: 0.056
