# The paper's simulation study as a robustness campaign (issue 12): its three scenarios and
# three controllers over the uncertainty the paper leaves out. 10,000 samples: sample i flies
# scenario s(i mod 3 + 1) (3,334 / 3,333 / 3,333), each sample flown by all three controllers
# on the same draw (paired: 30,000 flights, about 1.0e9 vehicle-steps), so the controllers are
# compared on the same vehicles and the same disturbances.
name: paper
description: >-
  s1-s3 with SOSMC, FOSMC and SOSMC-HGA in the paper's setting (ideal actuator, measured Euler
  rates), the real vehicle's mass and each principal inertia ±20 % of the model's, the
  disturbance amplitudes (d3, d4) ±50 %, the control rate one of the divisors of the 1 kHz
  plant rate from 50 to 1000 Hz (log-spaced). Success: bounded and RMSE x, y, z each <= 0.1 m.
scenarios: [s1, s2, s3]
controllers: [sosmc, fosmc, sosmc_hga]
conditions: [ideal]
samples: 10000
seed: 2024
chunk_size: 2500                   # 4 chunks: balanced on 2 workers; the batch engine is ~2.3x faster per call at 2500 than at 500
actuator: ideal
euler_rates: measured
tolerance: {x: 0.1, y: 0.1, z: 0.1}
parameters:
  plant.mass_kg: {uniform: "±20 %"}
  plant.ixx_kg_m2: {uniform: "±20 %"}
  plant.iyy_kg_m2: {uniform: "±20 %"}
  plant.izz_kg_m2: {uniform: "±20 %"}
  scenario.disturbances[*].amplitude: {uniform: "±50 %"}
  # a few rates rather than a snapped log-uniform (20 decimations): the batch engine steps each
  # control rate as one group, so few groups of many vehicles run faster; same range
  control_rate_hz: {choice: [50, 100, 125, 200, 250, 500, 1000]}
