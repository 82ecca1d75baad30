# SOSMC, eqs (26)-(45): sigma = e' + c |e|^1/2 sgn(e), sigma' = -beta sgn(sigma).
# c and beta are the paper's values verbatim (Section IV).
# |e|^1/2 sgn(e) is regularised as e (e^2 + delta^2)^(-1/4) (errata: numerical traps), so that
# the equivalent control c e' / (2 |e|^1/2) stays finite at e = 0.
c:    {z: 17.0,  phi: 5.0, theta: 5.0, psi: 10.0}
beta: {z: 100.0, phi: 8.0, theta: 8.0, psi: 0.3}
reg_length_m: 0.01
reg_angle_rad: 0.01
