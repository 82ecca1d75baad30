"""smc-offboard: second-order sliding-mode control of a quadrotor, in process and over MAVLink."""

__version__ = "0.1.0"
