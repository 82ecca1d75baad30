# The campaign a user of a real vehicle needs (issue 23): how often does sosmc_hw stay within
# tolerance, against PX4's cascade, over the vehicle's and the world's uncertainty. The `field`
# condition (params/conditions/field.yaml: px4-ekf's estimate and link, wind with Dryden gusts
# through rotor drag, the airframe's mismatch, CoG, motor lag, battery sag, 2 % loss) with its
# noise seeded per sample, and on top of it per sample:
# - the real vehicle's mass and each principal inertia U(±20 %) of field's airframe (the
#   scenario's plant; field's own +15 % / +20 % mismatch still applies: mass 0.92-1.38 x the
#   controller's model);
# - a steady wind of U(0, 10) m/s from a bearing U(0, 360) deg (horizontal: field's 5 m/s
#   from the west replaced; a speed and a direction, not per-axis uniform);
# - gust intensity light to severe: MIL-F-8785C's Dryden W20 (the wind at 20 ft) from 15 kt
#   (light, 7.72 m/s) to 45 kt (severe, 23.15 m/s), uniform; moderate is 30 kt (15.43 m/s);
# - telemetry and setpoint latency, each log-U(x0.5, x3) of field's own (3 ms / 2 ms; the
#   5 ms jitters kept): a factor, so halving and doubling weigh alike;
# - the control rate one of the divisors of the 1 kHz plant rate from 50 to 500 Hz (a few
#   rates rather than 19 snapped ones: the batch engine steps each rate as one group).
# 10,000 samples: sample i flies s(i mod 3 + 1), each flown by both controllers on the same draw
# (paired: 20,000 flights, about 6.7e8 vehicle-steps). The MAVLink path's setting: motors,
# differentiated Euler rates. Success: bounded and RMSE x, y, z each <= 0.2 m.
name: field
description: >-
  s1-s3 with sosmc_hw and px4_cascade, paired, under the field condition (its noise seeded per
  sample) with mass and each inertia ±20 %, a 0-10 m/s wind from any direction, Dryden gusts
  light to severe (W20 15-45 kt), telemetry and setpoint latency x0.5-x3 of field's, and a
  control rate of 50-500 Hz; motors, differentiated Euler rates. Success: bounded and RMSE x,
  y, z each <= 0.2 m.
scenarios: [s1, s2, s3]
controllers: [sosmc_hw, px4_cascade]
conditions: [field]
samples: 10000
seed: 2023
chunk_size: 1667                   # 6 chunks, two per scenario: on 2 workers each flies one of s1, s2, s3
                                   # (LPT); 3,334 flights per batch call share the engine's per-row work
actuator: motors
euler_rates: differentiated
tolerance: {x: 0.2, y: 0.2, z: 0.2}
parameters:
  plant.mass_kg: {uniform: "±20 %"}
  plant.ixx_kg_m2: {uniform: "±20 %"}
  plant.iyy_kg_m2: {uniform: "±20 %"}
  plant.izz_kg_m2: {uniform: "±20 %"}
  conditions.wind.mean_enu_m_s.speed: {uniform: [0.0, 10.0]}
  conditions.wind.mean_enu_m_s.from_deg: {uniform: [0.0, 360.0]}
  conditions.wind.turbulence.w20_m_s: {uniform: [7.717, 23.150]}
  conditions.link.telemetry_latency_s: {log_uniform: "×0.5-×3"}
  conditions.link.setpoint_latency_s: {log_uniform: "×0.5-×3"}
  control_rate_hz: {choice: [50, 100, 125, 200, 250, 500]}
