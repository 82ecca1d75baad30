# FOSMC of ref. [31]: linear surface sigma = e' + lam e, same reaching law and the same beta as
# SOSMC, so the comparison isolates the surface. The paper does not print [31]'s lambda; ours:
# lam = c of SOSMC, channel by channel, i.e. both surfaces have the same slope at |e| = 1.
lam:  {z: 17.0,  phi: 5.0, theta: 5.0, psi: 10.0}
beta: {z: 100.0, phi: 8.0, theta: 8.0, psi: 0.3}
