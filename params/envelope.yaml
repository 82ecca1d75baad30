# The flight envelope of smc-offboard (issue 24 item 2): beyond any of these limits the offboard
# switches the autopilot to its own position hold (PX4 AUTO.LOITER, ArduCopter BRAKE), logs
# which limit and by how much (metrics.json "envelope_breach"), and exits 1 once it holds.
# Checked at every control step on the estimate, in the take-off and the scenario; heights and
# the fence are about the take-off point. Each has a flag (smc-offboard --help).
max_tilt_deg: 60.0            # the body z axis from the vertical (the autopilots cap theirs at 45:
                              # MPC_TILTMAX_AIR, ANGLE_MAX; ArduCopter's own s3 take-off reached 45.0)
max_body_rate_deg_s: 600.0    # |omega|, the body-rate vector's magnitude (ArduCopter lifts off at 364)
min_altitude_m: 0.3           # scenario phase only (the take-off starts on the ground)
max_altitude_m: 15.0
fence: cylinder               # cylinder (fence_radius_m) or box (fence_half_x_m east, _y_ north)
fence_radius_m: 10.0
fence_half_x_m: 10.0
fence_half_y_m: 10.0
max_tracking_error_m: 1.5     # |p - p_ref| in the scenario, held longer than tracking_hold_s
tracking_hold_s: 1.0
saturation_hold_s: 2.0        # the thrust pinned at one end of its range (mixer, SET_ATTITUDE_TARGET) longer
                              # than this (the paper's laws pin it up to 1.33 s as s1 starts)
