name: s1
description: >-
  Helix tracking, no external disturbance, the vehicle starts 1 m below the reference
  (paper Section IV.A, Figs. 2-6).
duration_s: 20.0
ts_s: 0.001
trajectory:
  kind: helix          # (cos 0.5t, sin 0.5t, 2 + 0.1t), errata.md proposal
  radius_m: 1.0
  omega_rad_s: 0.5
  z0_m: 2.0
  climb_m_s: 0.1
  yaw_rad: 0.0
initial:
  pos_offset_enu_m: [0.0, 0.0, -1.0]
  at_reference_velocity: false   # starts at rest
disturbances: []
