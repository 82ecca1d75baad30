"""The plant: 12-state quadrotor dynamics, mixer, actuators, integrator."""
