# SOSMC-HGA, eq (46): the switching term -beta sgn(sigma) is passed through K/(T s + 1) while
# |sigma| <= sigma_d. All values are the paper's (Section IV.C), verbatim.
c:    {z: 17.0,  phi: 5.0, theta: 5.0, psi: 10.0}
beta: {z: 100.0, phi: 8.0, theta: 8.0, psi: 0.3}
reg_length_m: 0.01
reg_angle_rad: 0.01
hga:
  sigma_d: 0.1
  gain:            {z: 0.2,  phi: 0.01,   theta: 0.01,   psi: 0.088}
  time_constant_s: {z: 0.04, phi: 0.0004, theta: 0.0004, psi: 0.00007}
