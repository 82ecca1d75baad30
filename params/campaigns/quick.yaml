# A small campaign for tests and CI: the first second of s2 and s3, the paper's three
# controllers, 12 samples (6 per scenario, each flown by every controller: paired); seconds.
name: quick
description: >-
  The paper's three controllers on the first second of s2 and s3, with ±20 % mass and
  inertia, ±50 % disturbance amplitude and a control rate of 50-1000 Hz.
scenarios: [s2, s3]
controllers: [sosmc, fosmc, sosmc_hga]
conditions: [ideal]
samples: 12
seed: 1
chunk_size: 3
duration_s: 1.0
tolerance: {x: 0.1, y: 0.1, z: 0.1}
parameters:
  plant.mass_kg: {uniform: "±20 %"}
  plant.ixx_kg_m2: {uniform: "±20 %"}
  plant.iyy_kg_m2: {uniform: "±20 %"}
  plant.izz_kg_m2: {uniform: "±20 %"}
  scenario.disturbances[*].amplitude: {uniform: "±50 %"}
  control_rate_hz: {log_uniform: [50, 1000]}
