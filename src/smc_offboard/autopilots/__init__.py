"""What the autopilots run themselves, in ENU/FLU and with no I/O: PX4's position -> attitude ->
rate cascade and its actuator normalisation, ArduCopter's attitude controller (ATC), its
integrated rate target and ``thrust_heading_rotation``. The SITL's personalities fly them; the
offboard predicts them (``offboard/``) and ``control.px4_cascade`` wraps PX4's as a controller.
Nothing here imports the offboard client or the SITL.
"""
