name: viviani
description: >-
  s3's Viviani curve without its injected disturbance: the path as a real autopilot flies it
  (no d4 there), for comparing the personalities with the real PX4 and ArduCopter SITLs.
duration_s: 40.0
ts_s: 0.001
trajectory:
  kind: viviani
  a_m: 1.0
  omega_rad_s: 0.3141592653589793
  z0_m: 2.5
  yaw_rad: 0.0
initial:
  pos_offset_enu_m: [0.0, 0.0, 0.0]
  at_reference_velocity: true
disturbances: []
