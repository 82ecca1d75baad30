"""Simulation in process: the closed loop (``loop.simulate``) and its compiled twin, the
scenarios' trajectories and disturbances, the Euler-rate estimate, and ``smc-sim bench``."""
