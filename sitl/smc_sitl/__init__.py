"""smc-sitl: a Python quadrotor flight controller that speaks MAVLink 2 over UDP like PX4 SITL."""
