# PX4 1.15 SIH as px4-sih.yaml, but the estimate's error is the one recorded in the shared ULog
# px4-v1.15-sih-sosmc_hw-attitude-s1.ulg (../shared/data/logs, section 6): EKF2's position (less its frame
# offset), velocity, attitude and body-rate error against SIH's ground truth, replayed from this
# flight's take-off (replay/px4-v1.15-sih-sosmc_hw-attitude-s1.csv.gz, written by
# smc_offboard.logs.estimate_logs.write_replay from that ULog). It reproduces that recorded
# flight's error; campaigns use px4-sih (the random model fitted to all three ULogs).
base: px4-sih
description: "PX4 1.15 SIH with EKF2's recorded error of px4-v1.15-sih-sosmc_hw-attitude-s1.ulg; UDP link"
estimate:
  # the recorded error holds the white part, the slow part and the lag: the random model is off
  pos_sigma_m: [0.0, 0.0, 0.0]
  vel_sigma_m_s: [0.0, 0.0, 0.0]
  att_sigma_rad: [0.0, 0.0, 0.0]
  rate_sigma_rad_s: [0.0, 0.0, 0.0]
  pos_bias_walk_m_sqrt_s: [0.0, 0.0, 0.0]
  vel_bias_walk_m_s_sqrt_s: [0.0, 0.0, 0.0]
  att_bias_walk_rad_sqrt_s: [0.0, 0.0, 0.0]
  replay:
    series: replay/px4-v1.15-sih-sosmc_hw-attitude-s1.csv.gz
    align: takeoff
