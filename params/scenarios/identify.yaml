name: identify
description: >-
  smc-offboard --identify: hover 2 m above the take-off point while the law's command gets
  doublets on roll, pitch, yaw and a collective step in turn, hover between them
  (smc_offboard.control.excitation.schedule; tests/identify/test_identify_rates.py checks that
  this file and excitation.identification_scenario agree).
duration_s: 19.7
ts_s: 0.004
trajectory:
  kind: hover
  pos_enu_m: [0.0, 0.0, 2.0]
  yaw_rad: 0.0
disturbances: []
