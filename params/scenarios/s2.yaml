name: s2
description: >-
  Viviani's curve ("Vivian"), matched vanishing disturbance d3(t) = s(t) - s(t-1) on channel (19),
  no initial perturbation (paper Section IV.B, Fig. 7).
duration_s: 40.0
ts_s: 0.001
trajectory:
  kind: viviani        # (a(1+cos s), a sin s, z0 + 2a sin(s/2)), s = 2 pi t / 20, s in [0, 4 pi]
  a_m: 1.0
  omega_rad_s: 0.3141592653589793
  z0_m: 2.5
  yaw_rad: 0.0
initial:
  pos_offset_enu_m: [0.0, 0.0, 0.0]
  at_reference_velocity: true
disturbances:
  - kind: pulse        # 1 m/s^2 on w' (19) for 0 <= t < 1 s
    amplitude: 1.0
    start_s: 0.0
    stop_s: 1.0
    channels: [19]
