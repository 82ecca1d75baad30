# x-y loop and flat mapping, shared by all three controllers so that the comparison isolates
# the altitude/attitude sliding surfaces (the paper does not give them; errata.md proposal):
#   a = p''_ref - kd (p' - p'_ref) - kp (p - p_ref),  a_z = z''_ref
#   theta_ref = atan2(a_x cos psi + a_y sin psi, a_z + g)
#   phi_ref   = atan2((a_x sin psi - a_y cos psi) cos theta_ref, a_z + g)
# phi_ref, theta_ref and their first two derivatives come from a 2nd-order command filter.
kp_xy_1_s2: 4.0
kd_xy_1_s: 4.0
max_tilt_rad: 0.5
filter_omega_rad_s: 40.0
filter_zeta: 1.0
min_tilt_cos: 0.2
