name: s3
description: >-
  Viviani's curve with the non-vanishing disturbance d4(t) = 2.5 sin 3t added to channels
  (20)-(24): matched in P', Q', R', mismatched in phi', theta' (paper Sections IV.B-C, Figs. 8-12).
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
disturbances:
  - kind: sine
    amplitude: 2.5
    omega_rad_s: 3.0
    channels: [20, 21, 22, 23, 24]
