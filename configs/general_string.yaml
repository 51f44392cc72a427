# The general class of the paper's eq. (Sys:Plant), written out by hand: a string with
# varying tension and a little viscous damping on the momentum (G0 > 0 gives R > 0).
# Strain q = w_zeta at the half grid, momentum p = rho w_t at the integer grid;
# P1 pairs them, L = diag(T(z), 1/rho). Fixed at z = 0, force actuated at z = 1.
name: general-string
plant:
  model: general
  domain: [0.0, 1.0]
  variables: [q, p]
  kinds: [strain, momentum]
  P1: [[0, 1], [1, 0]]
  P0: [[0, 0], [0, 0]]
  G0: [[0, 0], [0, 0.05]]
  L: ["1 + 0.5*z", 1.0]
  boundary: {left: fixed, right: [q]}
  n_c: 40
design:
  lqr: {Q: 1.0, R: 1.0}
  R_c: auto
verify: {n_c: 120}
simulate:
  t_end: 20.0
  dt: 1.0e-3
  reference: [{time: 10.0, port: q, value: 1.0}]
